//! What the CPU can do, detected at run time: hot loops compiled for AVX2 are chosen
//! only where it has the instructions, and a portable build runs everywhere else.

/// Whether this CPU has AVX2 and FMA (x86-64 only).
pub(crate) fn avx2_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}
