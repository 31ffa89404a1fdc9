//! The skinner against an independent, deliberately plain reference: dense 4×4 nalgebra matrices
//! per joint and per vertex, smplx's `batch_rigid_transform` written out literally.

mod common;

use common::{Rng, random_vec, synthetic_hand};
use nalgebra::{Matrix3, Matrix4, Rotation3, Vector3, Vector4};
use sharpy_hand::model::{HandModel, NUM_POSE_FEATURES, Side};
use sharpy_hand::pose::{HandPose, ManoInput, ManoParams};
use sharpy_hand::skinning::{SkinOutput, Skinner};

struct Reference {
    vertices: Vec<Vector3<f64>>,
    normals: Vec<Vector3<f64>>,
    joints: Vec<Vector3<f64>>,
    keypoints: Vec<Vector3<f64>>,
}

fn reference(model: &HandModel, p: &ManoParams) -> Reference {
    let n = model.v_template.len();
    let v_shaped: Vec<Vector3<f64>> = (0..n)
        .map(|v| {
            Vector3::from_fn(|a, _| {
                model.v_template[v][a]
                    + (0..10)
                        .map(|k| model.shapedirs[(v * 3 + a) * 10 + k] * p.betas[k])
                        .sum::<f64>()
            })
        })
        .collect();
    let joints_rest: Vec<Vector3<f64>> = model
        .j_regressor
        .iter()
        .map(|row| row.iter().map(|&(v, w)| v_shaped[v as usize] * w).sum())
        .collect();
    let rots: Vec<Matrix3<f64>> = (0..16)
        .map(|k| {
            let r = Vector3::new(p.pose[3 * k], p.pose[3 * k + 1], p.pose[3 * k + 2]);
            Rotation3::new(r).into_inner()
        })
        .collect();
    let mut feat = vec![0.0; NUM_POSE_FEATURES];
    for k in 1..16 {
        let d = rots[k] - Matrix3::identity();
        for r in 0..3 {
            for c in 0..3 {
                feat[9 * (k - 1) + 3 * r + c] = d[(r, c)];
            }
        }
    }
    let v_posed: Vec<Vector3<f64>> = (0..n)
        .map(|v| {
            v_shaped[v]
                + Vector3::from_fn(|a, _| {
                    (0..NUM_POSE_FEATURES)
                        .map(|q| model.posedirs[(v * 3 + a) * 135 + q] * feat[q])
                        .sum()
                })
        })
        .collect();
    let make = |r: &Matrix3<f64>, t: Vector3<f64>| {
        let mut m = Matrix4::identity();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(r);
        m.fixed_view_mut::<3, 1>(0, 3).copy_from(&t);
        m
    };
    let mut g: Vec<Matrix4<f64>> = Vec::new();
    for k in 0..16 {
        if k == 0 {
            g.push(make(&rots[0], joints_rest[0]));
        } else {
            let par = model.parents[k] as usize;
            g.push(g[par] * make(&rots[k], joints_rest[k] - joints_rest[par]));
        }
    }
    // smplx: rel_transforms = transforms − pad(transforms · [J; 0]).
    let a: Vec<Matrix4<f64>> = (0..16)
        .map(|k| {
            let jh = Vector4::new(joints_rest[k].x, joints_rest[k].y, joints_rest[k].z, 0.0);
            let mut m = g[k];
            let c = g[k] * jh;
            for r in 0..4 {
                m[(r, 3)] -= c[r];
            }
            m
        })
        .collect();
    let t = Vector3::new(p.trans[0], p.trans[1], p.trans[2]);
    let vertices: Vec<Vector3<f64>> = (0..n)
        .map(|v| {
            let tv: Matrix4<f64> = (0..16).map(|k| a[k] * model.weights[v][k]).sum();
            let h = tv * v_posed[v].push(1.0);
            h.xyz() + t
        })
        .collect();
    let mut normals = vec![Vector3::zeros(); n];
    for f in &model.faces {
        let [i, j, k] = f.map(|x| x as usize);
        let c = (vertices[j] - vertices[i]).cross(&(vertices[k] - vertices[i]));
        normals[i] += c;
        normals[j] += c;
        normals[k] += c;
    }
    normals.iter_mut().for_each(|x| *x = x.normalize());
    let joints: Vec<Vector3<f64>> = g
        .iter()
        .map(|m| m.fixed_view::<3, 1>(0, 3).into_owned() + t)
        .collect();
    let tip = |f: usize| vertices[model.tip_vertices[f] as usize];
    let order = [
        0, 13, 14, 15, 100, 1, 2, 3, 101, 4, 5, 6, 102, 10, 11, 12, 103, 7, 8, 9, 104,
    ];
    let keypoints = order
        .iter()
        .map(|&i| if i >= 100 { tip(i - 100) } else { joints[i] })
        .collect();
    Reference {
        vertices,
        normals,
        joints,
        keypoints,
    }
}

fn max_err(a: &[[f64; 3]], b: &[Vector3<f64>]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (Vector3::new(x[0], x[1], x[2]) - y).amax())
        .fold(0.0, f64::max)
}

fn check(model: &HandModel, p: &ManoParams, out: &mut SkinOutput, skinner: &Skinner) {
    skinner.forward(p, out);
    let r = reference(model, p);
    assert!(max_err(&out.vertices, &r.vertices) < 1e-6, "vertices");
    assert!(max_err(&out.normals, &r.normals) < 1e-6, "normals");
    assert!(max_err(&out.joints, &r.joints) < 1e-6, "joints");
    assert!(max_err(&out.keypoints, &r.keypoints) < 1e-6, "keypoints");
}

#[test]
fn matches_reference_on_random_parameters() {
    let mut rng = Rng(7);
    for side in [Side::Right, Side::Left] {
        let model = synthetic_hand(side, 12, true, 3);
        let skinner = Skinner::new(&model).expect("valid model");
        let mut out = skinner.output();
        for _ in 0..5 {
            let p = ManoParams {
                pose: random_vec(&mut rng, 1.2),
                betas: random_vec(&mut rng, 2.0),
                trans: random_vec(&mut rng, 0.5),
            };
            check(&model, &p, &mut out, &skinner);
        }
    }
}

#[test]
fn pca_and_hand_mean_resolve_like_manopth() {
    let model = synthetic_hand(Side::Right, 8, true, 5);
    let skinner = Skinner::new(&model).expect("valid model");
    let mut out = skinner.output();
    let coeffs = vec![0.5, -0.3, 0.2, 0.1, -0.4, 0.25];
    for flat in [true, false] {
        let input = ManoInput {
            global_rot: [0.1, 0.2, -0.3],
            hand_pose: HandPose::Pca(coeffs.clone()),
            betas: [0.3; 10],
            trans: [0.0, 0.0, 0.5],
            flat_hand_mean: flat,
        };
        let p = input.resolve(&model).expect("resolves");
        for d in 0..45 {
            let mut e = if flat { 0.0 } else { model.hands_mean[d] };
            for (i, c) in coeffs.iter().enumerate() {
                e += c * model.hands_components[i * 45 + d];
            }
            assert!((p.pose[3 + d] - e).abs() < 1e-12);
        }
        check(&model, &p, &mut out, &skinner);
    }
    let too_many = ManoInput {
        global_rot: [0.0; 3],
        hand_pose: HandPose::Pca(vec![0.0; 46]),
        betas: [0.0; 10],
        trans: [0.0; 3],
        flat_hand_mean: true,
    };
    assert!(too_many.resolve(&model).is_err());
}

#[test]
fn bad_models_are_rejected_not_panicking() {
    let mut model = synthetic_hand(Side::Right, 4, false, 1);
    model.faces.push([0, 1, 100_000]);
    assert!(Skinner::new(&model).is_err());
    let mut model = synthetic_hand(Side::Right, 4, false, 1);
    model.shapedirs.pop();
    assert!(Skinner::new(&model).is_err());
    let mut model = synthetic_hand(Side::Right, 4, false, 1);
    model.parents[3] = 0;
    assert!(Skinner::new(&model).is_err());
}

#[test]
fn non_finite_parameters_do_not_panic() {
    let model = synthetic_hand(Side::Right, 4, true, 1);
    let skinner = Skinner::new(&model).expect("valid model");
    let mut out = skinner.output();
    let mut p = ManoParams::default();
    p.pose[5] = f64::NAN;
    skinner.forward(&p, &mut out);
    assert!(ManoParams::from_slices(&[f64::NAN; 48], &[0.0; 10], &[0.0; 3]).is_err());
    assert!(ManoParams::from_slices(&[0.0; 47], &[0.0; 10], &[0.0; 3]).is_err());
}
