/*
 * TD_KERNEL_CLONES: a hot loop of the time step compiled twice, for the
 * baseline x86-64 (SSE2, two doubles per instruction) and for AVX2 (four),
 * the copy chosen once at load time by the processor's features (GCC's
 * target_clones through a glibc ifunc).  The binary still runs on any
 * x86-64.  The results are the same bits on both copies: the build is ISO C
 * (-std=c11), so GCC contracts no multiply-add into an FMA, and without
 * -ffast-math it reorders no floating-point sum; AVX2 only does the same
 * operations four at a time.  No AVX-512 copy: valgrind (3.19) cannot run
 * it.  Private to the library.
 */
#ifndef TD_CORE_KERNEL_H
#define TD_CORE_KERNEL_H

#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__) && \
    !defined(TD_NO_KERNEL_CLONES)
#define TD_KERNEL_CLONES __attribute__((target_clones("avx2", "default")))
#define TD_KERNEL_CLONES_ON 1
#else
#define TD_KERNEL_CLONES
#define TD_KERNEL_CLONES_ON 0
#endif

/* GNU C vectors of two and four doubles, for the kernels' explicitly
 * paired sums (one SSE2 register; one AVX2 register or two SSE2 ones). */
typedef double v2d __attribute__((vector_size(16)));
typedef double v4d __attribute__((vector_size(32)));

/* 1 when the code that runs has vector registers enough for many vector
 * accumulators at once: the AVX2 copy (16 registers of four doubles), a
 * build for AVX2, or a processor other than x86-64 (aarch64 has 32);
 * 0 on the baseline x86-64 copy, whose 16 registers hold two doubles
 * each, so that a loop with many accumulators spills them and puts a store
 * and a load on each sum's chain.  A loop may then take its sums a few at a
 * time; the sums are the same bits either way. */
static inline int td_kernel_wide_registers(void)
{
#if TD_KERNEL_CLONES_ON
    return __builtin_cpu_supports("avx2");
#elif defined(__x86_64__) && !defined(__AVX2__)
    return 0;
#else
    return 1;
#endif
}

#endif
