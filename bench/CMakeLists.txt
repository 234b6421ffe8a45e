# Benchmarks (Google Benchmark). Each benchmark runs its baseline in the same process and
# reports the ratio, since absolute times drift on a shared machine. `make bench` runs them all.
add_custom_target(bench_all)
function(toile_add_bench name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(bench_${name} ${ARG_SOURCES})
  target_link_libraries(bench_${name} PRIVATE ${ARG_LIBS})
  toile_warnings(bench_${name})
  add_dependencies(bench_all bench_${name})
endfunction()

add_library(toile_bench_main STATIC bench_main.cc)
target_link_libraries(toile_bench_main PUBLIC benchmark::benchmark)
toile_warnings(toile_bench_main)

toile_add_bench(core SOURCES core/camera_model_bench.cc LIBS toile::core opencv_calib3d toile_bench_main)
toile_add_bench(sim SOURCES sim/capture_bench.cc LIBS toile::sim toile_bench_main)
target_compile_definitions(bench_sim PRIVATE TOILE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
toile_add_bench(processing SOURCES processing/decode_bench.cc processing/chain_bench.cc processing/heightfield_bench.cc processing/reflectance_bench.cc
                LIBS toile::processing opencv_structured_light opencv_imgproc TBB::tbb toile_bench_main)
toile_add_bench(render SOURCES render/render_bench.cc LIBS toile::render toile::sim toile_bench_main)
# The whole processing of the demo's session against its read-and-decode floor; the session is
# scanned by the toile CLI once and cached under the build directory.
toile_add_bench(daemon SOURCES daemon/processing_bench.cc LIBS toile::daemon TBB::tbb toile_bench_main)
add_dependencies(bench_daemon toile)
target_compile_definitions(bench_daemon PRIVATE TOILE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                           TOILE_CLI="$<TARGET_FILE:toile>" TOILE_BENCH_CACHE="${CMAKE_BINARY_DIR}/bench-cache")
