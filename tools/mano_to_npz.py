#!/usr/bin/env python3
"""Convert MANO_RIGHT.pkl / MANO_LEFT.pkl to the .npz that sharpy loads, without chumpy.

The MANO pickles (Python 2, protocol 2) hold numpy arrays, chumpy `Ch` objects and a scipy
sparse `J_regressor`. chumpy no longer installs on current numpy, so this script unpickles with
stub classes: every chumpy class becomes an object whose state is kept, and its array is read
from the state's `x` entry. Only numpy is required (scipy is not: the sparse regressor is read
from its `data`/`indices`/`indptr` state and written densely).

Usage: python3 tools/mano_to_npz.py MANO_RIGHT.pkl mano_right.npz
"""
import argparse
import pickle
import sys

import numpy as np


class _Stub:
    """Stands in for any chumpy / scipy class: keeps the pickled state."""

    def __init__(self, *args, **kwargs):
        self._args = args

    def __setstate__(self, state):
        self._state = state

    def __call__(self, *args, **kwargs):  # some pickles call reconstructors
        return self


class _Unpickler(pickle.Unpickler):
    def find_class(self, module, name):
        if module.startswith("chumpy") or module.startswith("scipy"):
            return type(name, (_Stub,), {"_module": module})
        return super().find_class(module, name)


def _array(obj, name):
    """A plain numpy array from a numpy array, a chumpy object or a scipy sparse matrix."""
    if isinstance(obj, np.ndarray):
        return obj
    if isinstance(obj, _Stub):
        state = getattr(obj, "_state", None)
        if isinstance(state, dict):
            if "x" in state:  # chumpy Ch: the value lives in `x`
                return np.asarray(state["x"])
            if {"data", "indices", "indptr"} <= set(state):  # scipy csc/csr matrix
                shape = tuple(state.get("_shape", state.get("shape")))
                dense = np.zeros(shape)
                data, ind, ptr = (np.asarray(state[k]) for k in ("data", "indices", "indptr"))
                csc = type(obj).__name__.startswith("csc")
                for outer in range(len(ptr) - 1):
                    for k in range(ptr[outer], ptr[outer + 1]):
                        if csc:
                            dense[ind[k], outer] += data[k]
                        else:
                            dense[outer, ind[k]] += data[k]
                return dense
    try:
        return np.asarray(obj)
    except Exception as exc:  # pragma: no cover - reported to the user
        raise SystemExit(f"{name}: cannot convert {type(obj).__name__} to an array: {exc}")


REQUIRED = [
    "v_template", "f", "shapedirs", "posedirs", "J_regressor", "weights",
    "kintree_table", "hands_components", "hands_mean",
]


def convert(src, dst):
    with open(src, "rb") as fh:
        data = _Unpickler(fh, encoding="latin1").load()
    out = {}
    for key in REQUIRED:
        if key not in data:
            raise SystemExit(f"{src}: array `{key}` is missing")
        out[key] = _array(data[key], key)
    out["v_template"] = out["v_template"].astype(np.float64)
    out["f"] = out["f"].astype(np.int32)
    out["kintree_table"] = out["kintree_table"].astype(np.int64)
    out["kintree_table"][0, 0] = -1  # MANO stores 2**32 - 1 for the root
    for key in ("shapedirs", "posedirs", "J_regressor", "weights", "hands_components", "hands_mean"):
        out[key] = np.ascontiguousarray(out[key], dtype=np.float64)
    if out["v_template"].shape[0] == 778:
        out["tip_vertices"] = np.array([745, 317, 444, 556, 673], dtype=np.int64)
    np.savez_compressed(dst, **out)
    for key, arr in out.items():
        print(f"{key:17s} {str(arr.shape):16s} {arr.dtype}")
    print(f"wrote {dst}")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("pkl", help="MANO_RIGHT.pkl or MANO_LEFT.pkl")
    p.add_argument("npz", help="output .npz")
    args = p.parse_args(argv)
    convert(args.pkl, args.npz)


if __name__ == "__main__":
    sys.exit(main())
