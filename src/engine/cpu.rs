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

/// Whether vector gathers are slower than the plain loads they replace:
/// so on AMD's CPUs (Zen 1 to 5 run them as microcode), where an AVX-512
/// screen of the grain pairs measured about 10 % slower than the AVX2 one
/// that fills its lanes by plain loads (Zen 5, `bench --only plain`).
#[cfg(target_arch = "x86_64")]
pub fn gathers_are_slow() -> bool {
    // Asked once: CPUID is slow, and in a virtual machine slower still.
    static AMD: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *AMD.get_or_init(|| {
        // Safety: CPUID leaf 0 exists on every x86_64 CPU (`unsafe` for
        // toolchains before `__cpuid` became safe).
        #[allow(unused_unsafe)]
        let leaf = unsafe { std::arch::x86_64::__cpuid(0) };
        let vendor = [leaf.ebx, leaf.edx, leaf.ecx];
        let bytes: Vec<u8> = vendor.iter().flat_map(|r| r.to_le_bytes()).collect();
        bytes == b"AuthenticAMD"
    })
}
