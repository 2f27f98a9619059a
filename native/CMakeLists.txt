cmake_minimum_required(VERSION 3.18...3.30)
project(vxpg_core LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")

find_package(Python 3.11 REQUIRED COMPONENTS Interpreter Development.Module)
execute_process(COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
                OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE nanobind_ROOT)
find_package(nanobind CONFIG REQUIRED)
find_package(Threads REQUIRED)

# NOMINSIZE: nanobind would otherwise build the whole module with -Os (no inlining).
# Embree 4: headers and link library prepared by tools/fetch_embree.sh (never committed).
set(EMBREE4_ROOT "${CMAKE_CURRENT_SOURCE_DIR}/../build/deps/embree4" CACHE PATH "prepared Embree 4 (include/, lib/)")
set(EMBREE4_INCLUDE_DIR "${EMBREE4_ROOT}/include" CACHE PATH "directory containing embree4/rtcore.h")
set(EMBREE4_LIBRARY "${EMBREE4_ROOT}/lib/libembree4.so.4" CACHE FILEPATH "libembree4.so.4 to link")
if(NOT EXISTS "${EMBREE4_INCLUDE_DIR}/embree4/rtcore.h")
  message(FATAL_ERROR "Embree 4 headers not found in ${EMBREE4_INCLUDE_DIR}: run tools/fetch_embree.sh")
endif()
add_library(embree4 SHARED IMPORTED)
set_target_properties(embree4 PROPERTIES IMPORTED_LOCATION "${EMBREE4_LIBRARY}"
                      INTERFACE_INCLUDE_DIRECTORIES "${EMBREE4_INCLUDE_DIR}")

# stb_image (header only) for parallel PNG/BMP/TGA texture decoding: tools/fetch_stb.sh.
set(STB_INCLUDE_DIR "${CMAKE_CURRENT_SOURCE_DIR}/../build/deps/stb/include" CACHE PATH "directory containing stb_image.h")
if(NOT EXISTS "${STB_INCLUDE_DIR}/stb_image.h")
  message(FATAL_ERROR "stb_image.h not found in ${STB_INCLUDE_DIR}: run tools/fetch_stb.sh")
endif()

option(VXPG_NOSTRIP "keep symbols (profiling with perf/callgrind)" OFF)
set(VXPG_STRIP_OPT "")
if(VXPG_NOSTRIP)
  set(VXPG_STRIP_OPT NOSTRIP)
endif()
nanobind_add_module(_core NB_STATIC NOMINSIZE ${VXPG_STRIP_OPT}
  cpp/adaptive_sampling.cpp cpp/guiding/adaptive.cpp cpp/guiding/box_sampler.cpp cpp/guiding/guide.cpp cpp/guiding/region_guide.cpp
  cpp/binding/module.cpp cpp/binding/parse.cpp cpp/binding/settings.cpp cpp/binding/scene.cpp
  cpp/binding/renderer.cpp cpp/binding/interactive.cpp cpp/binding/hooks_guide.cpp cpp/binding/hooks_sampling.cpp cpp/binding/graph_modes.cpp
  cpp/bsdf.cpp cpp/graph_modes.cpp cpp/memory.cpp cpp/envmap.cpp cpp/lights.cpp cpp/scene.cpp cpp/integrator.cpp cpp/integrator_guided.cpp cpp/interactive.cpp cpp/renderer.cpp cpp/selfcheck.cpp cpp/shader_graph.cpp cpp/spherical_rect.cpp cpp/spherical_triangle.cpp cpp/light_tree.cpp cpp/procedural.cpp cpp/texture.cpp cpp/image_io.cpp cpp/microfacet_albedo.cpp)
target_link_libraries(_core PRIVATE embree4 Threads::Threads ${CMAKE_DL_LIBS})
target_include_directories(_core SYSTEM PRIVATE "${STB_INCLUDE_DIR}")
set_source_files_properties(cpp/image_io.cpp PROPERTIES COMPILE_OPTIONS "-w")  # third-party header's warnings
# -fno-math-errno: sqrtf becomes one instruction instead of a libm call (errno is never read).
target_compile_options(_core PRIVATE -Wall -Wextra -Wno-unused-parameter -fno-math-errno)
target_link_options(_core PRIVATE -Wl,--as-needed)
install(TARGETS _core LIBRARY DESTINATION vxpg_core)
