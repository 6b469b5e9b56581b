//! What the CPU can do, for the kernels that have versions for wider
//! vector units (the results are the same bits on every version). A leaf.

/// Whether the CPU has every AVX-512 feature the engine's AVX-512 kernels
/// are compiled for (F, DQ, VL and BW; some early AVX-512 CPUs lack the
/// last three).
#[cfg(target_arch = "x86_64")]
pub fn has_avx512() -> bool {
    std::arch::is_x86_feature_detected!("avx512f")
        && std::arch::is_x86_feature_detected!("avx512dq")
        && std::arch::is_x86_feature_detected!("avx512vl")
        && std::arch::is_x86_feature_detected!("avx512bw")
}
