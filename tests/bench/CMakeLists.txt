# Benchmarks (docs/design.md section 7): built only with -DARMPC_BUILD_BENCHMARKS=ON, never run
# as tests (tests/CMakeLists.txt adds this folder only then). Report medians and p99 with the
# command that produced them.
find_package(benchmark REQUIRED)

# armpc_add_benchmark(<target> SOURCES <files...> [LIBRARIES <libs...>])
# For Google Benchmark sources add benchmark::benchmark_main to LIBRARIES.
function(armpc_add_benchmark target)
  cmake_parse_arguments(B "" "" "SOURCES;LIBRARIES" ${ARGN})
  add_executable(${target} ${B_SOURCES})
  target_link_libraries(${target} PRIVATE ${B_LIBRARIES})
  armpc_target_defaults(${target})
endfunction()

# Raw Cyclone DDS C ping-pong of a 2x2 loop's Measurement and Move: the floor any armpc
# round trip is measured against. Deliberately independent of service/dds.
armpc_add_benchmark(dds_pingpong SOURCES dds_pingpong.cpp LIBRARIES armpc_wire CycloneDDS::ddsc)
# The benchmark falls back to the loopback configuration when CYCLONEDDS_URI is unset,
# so running it by hand cannot put traffic on a real network.
target_compile_definitions(dds_pingpong PRIVATE ARMPC_LOOPBACK_XML="${ARMPC_LOOPBACK_XML}")

# Other benchmarks append here, e.g.:
#   armpc_add_benchmark(bench_qp SOURCES bench_qp.cpp LIBRARIES armpc_core benchmark::benchmark_main)

# The constrained move problem on recorded closed-loop QP sequences (docs/benchmarks.md,
# "solvers"): every stage alone, the whole chain per interval, Ipopt untuned vs tuned, and
# the Cholesky / mat-vec floors. A plain driver printing markdown tables (per-interval p50/p99).
# Includes core/qp/qp_backends.hpp (internal) for the Ipopt speed-settings hook.
armpc_add_benchmark(bench_qp SOURCES bench_qp.cpp LIBRARIES armpc_core)
target_include_directories(bench_qp PRIVATE ${PROJECT_SOURCE_DIR}/tests)  # tests/support fixtures

# The unconstrained step against its matrix-vector floor, and identification (docs/benchmarks.md).
armpc_add_benchmark(bench_core SOURCES bench_core.cpp LIBRARIES armpc_core benchmark::benchmark)

# Load driver: one process simulating N plants against one armpc-service (latency in
# lock-step, scale at a rate, search for the largest clean N). Reuses the runtime tests'
# ChildProcess / TempDir (ended by PID, removed on exit).
armpc_add_benchmark(armpc_load SOURCES load_driver.cpp LIBRARIES armpc_dds armpc_core CLI11::CLI11 Threads::Threads)
target_include_directories(armpc_load PRIVATE ${PROJECT_SOURCE_DIR}/tests/integration/runtime)
target_compile_definitions(armpc_load PRIVATE ARMPC_LOOPBACK_XML="${ARMPC_LOOPBACK_XML}")
add_dependencies(armpc_load armpc-service)
armpc_link_allocator(armpc_load)
