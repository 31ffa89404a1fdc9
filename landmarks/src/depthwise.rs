//! A channel-last depthwise convolution kernel for x86_64 with AVX2 and FMA, filed with tract's
//! kernel registry: MediaPipe's TFLite models are NHWC, and tract 0.23 has this kernel only for
//! aarch64 and wasm, so on x86_64 its scalar loop took half of each landmark pass.
//!
//! tract picks a registered kernel at run time by the instruction set it needs, so a machine
//! without AVX2 and FMA keeps tract's own loop, and other architectures are untouched.

#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::arch::x86_64::*;

    /// Depthwise convolution with the channel as the contiguous dim, tract's `DepthwiseCF32`
    /// contract: `len` output positions of `channels` channels each; point `i`, channel `c`, is
    /// `bias[c] + Σ_t kernel[tap_indices[t] * k_stride + c] · input[i * in_stride + offsets[t] + c]`,
    /// summed over the taps in order.
    ///
    /// # Safety
    /// The CPU has AVX2 and FMA (tract checks the routine's `isa` before it runs it). For every
    /// tap, every `i < len` and every `c < channels`, `input.offset(i * in_stride + offsets[t] + c)`
    /// and `kernel.add(tap_indices[t] * k_stride + c)` are readable; `channels` values are readable
    /// from `bias` and writable from `output.offset(i * out_stride)`.
    #[target_feature(enable = "avx2,fma")]
    #[allow(clippy::too_many_arguments)]
    pub unsafe fn depthwise_c_f32(
        input: *const f32,
        output: *mut f32,
        kernel: *const f32,
        tap_indices: &[usize],
        offsets: &[isize],
        bias: *const f32,
        channels: usize,
        k_stride: usize,
        len: usize,
        in_stride: isize,
        out_stride: isize,
    ) {
        let taps = tap_indices.len().min(offsets.len());
        unsafe {
            for i in 0..len as isize {
                let iptr = input.offset(i * in_stride);
                let optr = output.offset(i * out_stride);
                let mut c = 0usize;
                // Four accumulators of 8 channels: independent FMA chains hide its latency.
                while c + 32 <= channels {
                    let mut acc = [
                        _mm256_loadu_ps(bias.add(c)),
                        _mm256_loadu_ps(bias.add(c + 8)),
                        _mm256_loadu_ps(bias.add(c + 16)),
                        _mm256_loadu_ps(bias.add(c + 24)),
                    ];
                    for t in 0..taps {
                        let k = kernel.add(*tap_indices.get_unchecked(t) * k_stride + c);
                        let x = iptr.offset(*offsets.get_unchecked(t)).add(c);
                        for (lane, a) in acc.iter_mut().enumerate() {
                            *a = _mm256_fmadd_ps(
                                _mm256_loadu_ps(k.add(8 * lane)),
                                _mm256_loadu_ps(x.add(8 * lane)),
                                *a,
                            );
                        }
                    }
                    for (lane, a) in acc.iter().enumerate() {
                        _mm256_storeu_ps(optr.add(c + 8 * lane), *a);
                    }
                    c += 32;
                }
                while c + 8 <= channels {
                    let mut acc = _mm256_loadu_ps(bias.add(c));
                    for t in 0..taps {
                        let k = kernel.add(*tap_indices.get_unchecked(t) * k_stride + c);
                        let x = iptr.offset(*offsets.get_unchecked(t)).add(c);
                        acc = _mm256_fmadd_ps(_mm256_loadu_ps(k), _mm256_loadu_ps(x), acc);
                    }
                    _mm256_storeu_ps(optr.add(c), acc);
                    c += 8;
                }
                while c < channels {
                    let mut sum = *bias.add(c);
                    for t in 0..taps {
                        let k = *kernel.add(*tap_indices.get_unchecked(t) * k_stride + c);
                        let x = *iptr.offset(*offsets.get_unchecked(t)).add(c);
                        sum = k.mul_add(x, sum);
                    }
                    *optr.add(c) = sum;
                    c += 1;
                }
            }
        }
    }

    inventory::submit! {
        tract_linalg::routines::Routine {
            func: tract_linalg::routines::Func::DepthwiseC,
            arch: Some(tract_linalg::isa::Arch::X86_64),
            isa: tract_linalg::isa::IsaReq::ANY.needing(&[
                tract_linalg::isa::Isa::X86_64Avx2,
                tract_linalg::isa::Isa::X86_64Fma,
            ]),
            boost: 0,
            round_trip: false,
            factory: tract_linalg::routines::RoutineFactory::DepthwiseCF32 {
                name: "sharpy_x86_64_fma_depthwise_c_f32",
                run: depthwise_c_f32,
            },
        }
    }
}

/// The name of the channel-last depthwise kernel tract runs on this machine, `None` for its
/// scalar loop. On x86_64 it names the kernel's function too, so that the object holding the
/// kernel and its registration is linked into every binary that loads a model.
pub fn depthwise_kernel() -> Option<&'static str> {
    #[cfg(target_arch = "x86_64")]
    std::hint::black_box(x86::depthwise_c_f32 as tract_linalg::routines::DepthwiseCF32);
    tract_linalg::routines::best_for(
        tract_linalg::routines::Func::DepthwiseC,
        tract_tflite::prelude::DatumType::F32,
        &tract_linalg::isa::native(),
    )
    .map(|routine| routine.name())
}

#[cfg(all(test, target_arch = "x86_64"))]
mod tests {
    use super::x86::depthwise_c_f32;

    fn reference(
        input: &[f32],
        kernel: &[f32],
        taps: &[(usize, isize)],
        bias: &[f32],
        k_stride: usize,
        len: usize,
        in_stride: isize,
    ) -> Vec<f32> {
        let channels = bias.len();
        let mut out = vec![0.0f32; len * channels];
        for i in 0..len {
            for c in 0..channels {
                let mut sum = bias[c] as f64;
                for &(kix, off) in taps {
                    let x = input[(i as isize * in_stride + off) as usize + c] as f64;
                    sum += kernel[kix * k_stride + c] as f64 * x;
                }
                out[i * channels + c] = sum as f32;
            }
        }
        out
    }

    #[test]
    fn the_kernel_computes_the_depthwise_sum_for_every_channel_block() {
        if !(is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")) {
            eprintln!("no AVX2/FMA here: the kernel is not registered on such a machine");
            return;
        }
        // 45 channels: a 32-block, an 8-block and a 5-channel tail; k_stride > channels as in
        // a channel block of a wider kernel.
        for channels in [1usize, 7, 8, 32, 45, 77] {
            let k_stride = channels + 3;
            let taps: Vec<(usize, isize)> = (0..9).map(|t| (t, (t as isize) * channels as isize)).collect();
            let (len, in_stride) = (5usize, 2 * channels as isize);
            let extent = (len as isize * in_stride) as usize + 9 * channels + channels;
            let input: Vec<f32> = (0..extent)
                .map(|i| ((i * 7919 % 211) as f32 - 105.0) / 50.0)
                .collect();
            let kernel: Vec<f32> = (0..9 * k_stride)
                .map(|i| ((i * 104729 % 97) as f32 - 48.0) / 30.0)
                .collect();
            let bias: Vec<f32> = (0..channels).map(|c| c as f32 * 0.25 - 1.0).collect();
            let mut out = vec![f32::NAN; len * channels];
            let (idx, off): (Vec<usize>, Vec<isize>) = taps.iter().copied().unzip();
            unsafe {
                depthwise_c_f32(
                    input.as_ptr(),
                    out.as_mut_ptr(),
                    kernel.as_ptr(),
                    &idx,
                    &off,
                    bias.as_ptr(),
                    channels,
                    k_stride,
                    len,
                    in_stride,
                    channels as isize,
                );
            }
            let want = reference(&input, &kernel, &taps, &bias, k_stride, len, in_stride);
            for (k, (a, b)) in out.iter().zip(&want).enumerate() {
                assert!(
                    (a - b).abs() <= 1e-4 * (1.0 + b.abs()),
                    "{channels} channels, value {k}: {a} vs {b}"
                );
            }
        }
    }

    #[test]
    fn tract_runs_this_kernel_where_the_cpu_has_avx2_and_fma() {
        let want = (is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma"))
            .then_some("sharpy_x86_64_fma_depthwise_c_f32");
        assert_eq!(super::depthwise_kernel(), want);
    }
}
