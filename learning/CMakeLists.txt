# learning: neural networks on Eigen, GAIL/PPO/TRPO/BC, MemoryGAIL, CrowdGAIL. Uses sim only.
file(GLOB_RECURSE LEARNING_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(crowdgail_learning STATIC ${LEARNING_SOURCES})
target_include_directories(crowdgail_learning PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(crowdgail_learning PUBLIC crowdgail_sim Eigen3::Eigen PRIVATE tomlplusplus::tomlplusplus)

# Vector ISA of the learner (docs/nn.md, "Vector ISA"). The networks are GEMM- and
# transcendental-bound at batch 256: with AVX2 + FMA Eigen's kernels do 8-wide fused
# multiply-adds instead of SSE2's 4-wide multiply then add, with AVX-512 16-wide. Only the
# learner and what includes its headers (tools, tests, bench: PUBLIC, so every translation unit
# that shares Eigen objects with the learner agrees on packet size and alignment) get the flags;
# sim/ and render/ keep the Debian baseline, so the simulator's bit-exact CrowdNav match and the
# determinism hashes do not move (sim's API holds no Eigen types). -ffp-contract=off (root
# CMakeLists) still holds: the compiler never fuses a*b+c on its own; Eigen's explicit pmadd
# does. A given build and seed stay bit-identical; builds at different levels differ in the last
# bits (packet width changes summation order).
#   AUTO (default): probe the BUILD host: AVX-512 (F, DQ, VL, BW) + FMA if it has them, else
#                   AVX2 + FMA, else the baseline. The binaries then need such a CPU.
#   ON:             AVX2 + FMA without probing.     AVX512: AVX-512 + FMA without probing.
#   OFF:            the baseline (SSE2).
set(CROWDGAIL_LEARNING_SIMD AUTO CACHE STRING "vector ISA of crowdgail_learning: AUTO, ON (AVX2+FMA), AVX512 or OFF")
set_property(CACHE CROWDGAIL_LEARNING_SIMD PROPERTY STRINGS AUTO ON AVX512 OFF)
set(_cg_avx2_flags -mavx2 -mfma)
# GCC 12 reports false -Wmaybe-uninitialized inside its own avx512fintrin.h when Eigen's
# AVX-512 packets are inlined; the warning is switched off for those GCC builds only.
set(_cg_avx512_flags -mavx512f -mavx512dq -mavx512vl -mavx512bw -mavx2 -mfma $<$<CXX_COMPILER_ID:GNU>:-Wno-maybe-uninitialized>)
set(_cg_level baseline)
if(CROWDGAIL_LEARNING_SIMD STREQUAL "ON")
  set(_cg_level avx2)
elseif(CROWDGAIL_LEARNING_SIMD STREQUAL "AVX512")
  set(_cg_level avx512)
elseif(CROWDGAIL_LEARNING_SIMD STREQUAL "AUTO")
  if(NOT DEFINED CROWDGAIL_HOST_SIMD_LEVEL)
    # Exit code 2: AVX-512 F/DQ/VL/BW + FMA; 1: AVX2 + FMA; 0: neither.
    try_run(_cg_simd_run _cg_simd_compile
      SOURCE_FROM_CONTENT cg_simd_check.cpp [=[
int main() {
  __builtin_cpu_init();
  if (!(__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma"))) return 0;
  if (__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq") &&
      __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512bw")) return 2;
  return 1;
}
]=])
    set(_cg_host baseline)
    if(_cg_simd_compile AND _cg_simd_run EQUAL 2)
      set(_cg_host avx512)
    elseif(_cg_simd_compile AND _cg_simd_run EQUAL 1)
      set(_cg_host avx2)
    endif()
    set(CROWDGAIL_HOST_SIMD_LEVEL ${_cg_host} CACHE INTERNAL "vector ISA of the build host: baseline, avx2 or avx512")
  endif()
  set(_cg_level ${CROWDGAIL_HOST_SIMD_LEVEL})
elseif(NOT CROWDGAIL_LEARNING_SIMD STREQUAL "OFF")
  message(FATAL_ERROR "CROWDGAIL_LEARNING_SIMD is '${CROWDGAIL_LEARNING_SIMD}'; allowed: AUTO, ON, AVX512, OFF")
endif()
if(_cg_level STREQUAL "avx512")
  target_compile_options(crowdgail_learning PUBLIC ${_cg_avx512_flags})
elseif(_cg_level STREQUAL "avx2")
  target_compile_options(crowdgail_learning PUBLIC ${_cg_avx2_flags})
endif()
message(STATUS "crowdgail_learning vector ISA: ${_cg_level} (CROWDGAIL_LEARNING_SIMD=${CROWDGAIL_LEARNING_SIMD})")
