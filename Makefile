# VXPG — two commands do all set-up on a fresh Debian 12 machine:
#   make demo   # builds everything, renders sample_blends/{door_ajar,interior}.blend to build/demo/*.{exr,png}
#   make test   # builds everything, runs the tests under Blender 5.3 (Python 3.13) and 4.5 LTS (Python 3.11)
#   make test-blender  # the extension in a real Blender binary (Debian's 4.3, chroot): CI runs it too
SHELL := /bin/bash
ROOT := $(CURDIR)
PY313 ?= $(shell PYENV_VERSION=3.13.0 pyenv which python 2>/dev/null || command -v python3.13)
PY311 ?= $(shell PYENV_VERSION=3.11.7 pyenv which python 2>/dev/null || command -v python3.11)
V313 := build/venv313
V311 := build/venv311
# bpy 4.2, the oldest Blender the manifest claims: sample files are saved and opened with it
V42 := build/venv42
REQS := numpy pytest OpenEXR==3.5.3 scikit-build-core==1.2.0 nanobind==3.1.0 auditwheel==6.8.2 patchelf==0.19.3.0 \
        ninja scipy pillow matplotlib
BPY313 := bpy==5.3.0
BPY311 := bpy==4.5.15
BPY42 := bpy==4.2.23
VERSION := 0.1.0
WHEEL313 := wheels/vxpg_core-$(VERSION)-cp313-cp313-manylinux_2_34_x86_64.whl
WHEEL311 := wheels/vxpg_core-$(VERSION)-cp311-cp311-manylinux_2_34_x86_64.whl
NATIVE_SRC := $(wildcard native/cpp/*.cpp native/cpp/*.h native/cpp/*.inc native/cpp/guiding/*.cpp native/cpp/guiding/*.h \
                native/cpp/binding/*.cpp native/cpp/binding/*.h) native/CMakeLists.txt native/pyproject.toml \
              native/src/vxpg_core/__init__.py
EMBREE := build/deps/embree4/lib/libembree4.so.4
STB := build/deps/stb/include/stb_image.h
export BLENDER_USER_RESOURCES := $(ROOT)/build/blender_user
BLEND ?= sample_blends/door_ajar.blend
OUT ?= build/render/out.exr
ARGS ?=
PYTEST_ARGS ?=

.PHONY: all demo test test313 test311 test-blender render extension bench bench-mitsuba sample-blends clean toolchain

all: build/.installed313

toolchain:
	@command -v g++ >/dev/null && command -v cmake >/dev/null || { echo "error: g++ and cmake are required (apt-get install g++ cmake)"; exit 1; }
	@test -n "$(PY313)" || { echo "error: Python 3.13 not found (pyenv install 3.13.0 or set PY313=...)"; exit 1; }

$(V313)/.ok: | toolchain
	$(PY313) -m venv $(V313)
	$(V313)/bin/pip install -q --upgrade pip
	$(V313)/bin/pip install -q $(BPY313) $(REQS) flip-evaluator
	touch $@

$(V311)/.ok: | toolchain
	@test -n "$(PY311)" || { echo "error: Python 3.11 not found (pyenv install 3.11.7 or set PY311=...)"; exit 1; }
	$(PY311) -m venv $(V311)
	$(V311)/bin/pip install -q --upgrade pip
	$(V311)/bin/pip install -q $(BPY311) $(REQS)
	touch $@

$(V42)/.ok: | toolchain
	@test -n "$(PY311)" || { echo "error: Python 3.11 not found (pyenv install 3.11.7 or set PY311=...)"; exit 1; }
	$(PY311) -m venv $(V42)
	$(V42)/bin/pip install -q --upgrade pip
	$(V42)/bin/pip install -q $(BPY42) numpy
	touch $@

$(STB): tools/fetch_stb.sh
	tools/fetch_stb.sh

$(EMBREE): tools/fetch_embree.sh | $(V313)/.ok
	PY=$(V313)/bin/python PATCHELF=$(V313)/bin/patchelf tools/fetch_embree.sh

# Build + bundle Embree/TBB into a self-contained manylinux wheel (auditwheel repair).
define build_wheel
	rm -rf build/dist$(1) && mkdir -p wheels
	$(2)/bin/pip wheel ./native --no-build-isolation --no-deps -q -w build/dist$(1)
	PATH=$(ROOT)/$(2)/bin:$$PATH LD_LIBRARY_PATH=$(ROOT)/build/deps/embree4/lib \
	  $(2)/bin/auditwheel repair -w wheels build/dist$(1)/*.whl
	test -f $(3)
endef

$(WHEEL313): $(NATIVE_SRC) $(EMBREE) $(STB) | $(V313)/.ok
	$(call build_wheel,313,$(V313),$@)
$(WHEEL311): $(NATIVE_SRC) $(EMBREE) $(STB) | $(V311)/.ok
	$(call build_wheel,311,$(V311),$@)

build/.installed313: $(WHEEL313)
	$(V313)/bin/pip install -q --force-reinstall --no-deps $(WHEEL313)
	touch $@
build/.installed311: $(WHEEL311)
	$(V311)/bin/pip install -q --force-reinstall --no-deps $(WHEEL311)
	touch $@
build/.installed42: $(WHEEL311) | $(V42)/.ok
	$(V42)/bin/pip install -q --force-reinstall --no-deps $(WHEEL311)
	touch $@

demo: build/.installed313
	$(V313)/bin/python tools/vxpg_render.py sample_blends/door_ajar.blend --out build/demo/door_ajar.exr --force --denoise
	$(V313)/bin/python tools/vxpg_render.py sample_blends/interior.blend --out build/demo/interior.exr --force --denoise

render: build/.installed313
	$(V313)/bin/python tools/vxpg_render.py $(BLEND) --out $(OUT) $(ARGS)

# The extension zip needs both wheels; tests build it too (tests/test_extension.py).
extension: $(WHEEL313) $(WHEEL311) | $(V313)/.ok
	mkdir -p dist
	$(V313)/bin/python tools/blender_ext_cli.py build --source-dir . --output-dir dist

test: test313 test311

test313: build/.installed313 $(WHEEL311) build/.installed42
	$(V313)/bin/python -m pytest tests -q -ra $(PYTEST_ARGS)

# Under 4.5 the estimators' many-seed statistics (marker native_statistics) are left out: they
# test the native core, which is the same wheel code under both; every export path runs in both.
test311: build/.installed311 build/.installed42
	$(V311)/bin/python -m pytest tests -q -ra -m "not native_statistics" $(PYTEST_ARGS)

# A real Blender binary: Debian trixie's blender 4.3 in a debootstrap chroot (cached in
# build/blender-chroot, tools/blender_chroot.sh; needs root), the zip installed by Blender's CLI,
# blender -b renders, an animation, the Rendered viewport under Xvfb (screenshots in
# build/test-blender/gui/).
test-blender: extension build/.installed313
	$(V313)/bin/python -m pytest tests_blender -q -ra $(PYTEST_ARGS)

bench: build/.installed313
	$(V313)/bin/python bench/bench_throughput.py

# Mitsuba 3 (LLVM variant) beside Blender's environment, for bench/bench_mitsuba.py (needs root
# for Debian's libllvm19, which its JIT loads).
MITSUBA := mitsuba==3.9.1
build/venv_mitsuba/.ok: | toolchain
	test -e /usr/lib/x86_64-linux-gnu/libLLVM.so.19.1 || apt-get install -y -qq libllvm19
	$(PY311) -m venv build/venv_mitsuba
	build/venv_mitsuba/bin/pip install -q $(MITSUBA) numpy
	touch $@

bench-mitsuba: build/.installed313 build/venv_mitsuba/.ok
	$(V313)/bin/python bench/bench_mitsuba.py

# Saved by the oldest supported Blender (newer versions read older files, not the reverse).
sample-blends: build/.installed42
	$(V42)/bin/python tools/make_sample_blends.py

clean:
	rm -rf build/dist* build/native wheels dist build/.installed*

# --- Fuzzing and sanitizers (native core, without the binding) -------------------------------------
# clang 16 from Debian (apt-get install clang-16 libclang-rt-16-dev); ASan + UBSan, any UB fatal.
# fuzz-smoke: each libFuzzer target for FUZZ_SECONDS from seeds written by tools/fuzz_seeds.py.
# sanitize: the same targets replay their seeds and corpora, then native/fuzz/selftest renders
# scenes that exercise the core (textures, stacked bumps, guiding, many lights, cancel).
CLANG ?= clang++-16
FUZZ_SECONDS ?= 45
FUZZ := build/fuzz
CORE_SRC := $(wildcard native/cpp/*.cpp native/cpp/guiding/*.cpp)
BINDING_SRC := $(wildcard native/cpp/binding/*.cpp)
CORE_OBJ := $(patsubst native/cpp/%.cpp,$(FUZZ)/obj/%.o,$(CORE_SRC))
SAN := -std=c++17 -O1 -g -fPIC -fno-omit-frame-pointer -fsanitize=address,undefined -fno-sanitize-recover=undefined \
       -Inative/cpp -isystem build/deps/embree4/include -isystem build/deps/stb/include
SAN_LIBS := build/deps/embree4/lib/libembree4.so.4 -Wl,--disable-new-dtags,-rpath,$(ROOT)/build/deps/embree4/lib -lpthread -ldl
export UBSAN_OPTIONS := print_stacktrace=1:halt_on_error=1
export ASAN_OPTIONS := detect_leaks=1:abort_on_error=1

# Type stubs of the native module (native/src/vxpg_core/_core.pyi, shipped in the wheel) from
# nanobind's stubgen: `make stubs` writes them, `make stubs-check` (CI) fails when the committed
# file is not what the module built from this checkout gives.
.PHONY: stubs stubs-check
stubs: build/.installed313
	$(V313)/bin/python -m nanobind.stubgen -q -m vxpg_core._core -o native/src/vxpg_core/_core.pyi
stubs-check: build/.installed313
	@mkdir -p build/stubs
	$(V313)/bin/python -m nanobind.stubgen -q -m vxpg_core._core -o build/stubs/_core.pyi
	@diff -u native/src/vxpg_core/_core.pyi build/stubs/_core.pyi || \
	  { echo "native/src/vxpg_core/_core.pyi is stale: run make stubs"; exit 1; }

.PHONY: lint format
# Python: ruff (ruff.toml); C++: clang-format (.clang-format), both pinned from PyPI.
CXX_FILES := $(wildcard native/cpp/*.cpp native/cpp/*.h native/cpp/*/*.cpp native/cpp/*/*.h native/fuzz/*.cpp native/fuzz/*.h)
CLANG_FORMAT := $(V313)/bin/clang-format
$(CLANG_FORMAT): | $(V313)/.ok
	$(V313)/bin/pip install -q clang-format==19.1.7

lint: $(CLANG_FORMAT) | $(V313)/.ok
	@test -x $(V313)/bin/ruff || $(V313)/bin/pip install -q ruff==0.8.4
	$(V313)/bin/ruff check .
	@echo "clang-format --dry-run -Werror <C++ files of native/>"; $(CLANG_FORMAT) --dry-run -Werror $(CXX_FILES)

format: $(CLANG_FORMAT)
	@echo "clang-format -i <C++ files of native/>"; $(CLANG_FORMAT) -i $(CXX_FILES)

.PHONY: fuzz-smoke sanitize fuzz-toolchain
fuzz-toolchain:
	@command -v $(CLANG) >/dev/null || { apt-get update -qq && apt-get install -y -qq clang-16 libclang-rt-16-dev >/dev/null; }

$(FUZZ)/obj/%.o: native/cpp/%.cpp $(wildcard native/cpp/*.h native/cpp/*.inc native/cpp/guiding/*.h) $(EMBREE) $(STB) | fuzz-toolchain
	@mkdir -p $(dir $@)
	$(CLANG) $(SAN) -fsanitize=fuzzer-no-link -c $< -o $@

$(FUZZ)/%: native/fuzz/%.cpp native/fuzz/fuzz_input.h $(CORE_OBJ)
	$(CLANG) $(SAN) -fsanitize=fuzzer $< $(CORE_OBJ) $(SAN_LIBS) -o $@

$(FUZZ)/selftest: native/fuzz/selftest.cpp $(CORE_OBJ)
	$(CLANG) $(SAN) $< $(CORE_OBJ) $(SAN_LIBS) -o $@

# The binding too: the Python module built from the same sanitized objects (nanobind compiled in),
# loaded into a plain Python with the ASan runtime preloaded, runs the binding's random-input
# test (tests/test_binding_input.py needs no bpy, so conftest is left out).
NB_DIR = $(shell $(V313)/bin/python -c "import nanobind, os; print(os.path.dirname(nanobind.__file__))")
PY_INC = $(shell $(V313)/bin/python -c "import sysconfig; print(sysconfig.get_paths()['include'])")
EXT_SUFFIX = $(shell $(V313)/bin/python -c "import sysconfig; print(sysconfig.get_config_var('EXT_SUFFIX'))")
NB_FLAGS = -isystem $(NB_DIR)/include -isystem $(NB_DIR)/ext/robin_map/include -isystem $(PY_INC) -DNB_COMPACT_ASSERTIONS

$(FUZZ)/nb_combined.o: | $(V313)/.ok fuzz-toolchain
	@mkdir -p $(FUZZ)
	$(CLANG) $(SAN) $(NB_FLAGS) -Wno-everything -c $(NB_DIR)/src/nb_combined.cpp -o $@

$(FUZZ)/module/.ok: $(BINDING_SRC) native/cpp/binding/binding.h native/src/vxpg_core/__init__.py $(CORE_OBJ) $(FUZZ)/nb_combined.o
	@mkdir -p $(FUZZ)/module/vxpg_core
	cp native/src/vxpg_core/__init__.py $(FUZZ)/module/vxpg_core/
	$(CLANG) $(SAN) $(NB_FLAGS) -shared-libsan -shared $(BINDING_SRC) $(CORE_OBJ) $(FUZZ)/nb_combined.o \
	  $(SAN_LIBS) -o $(FUZZ)/module/vxpg_core/_core$(EXT_SUFFIX)
	touch $@

$(FUZZ)/seeds/.ok: tools/fuzz_seeds.py | $(V313)/.ok
	$(V313)/bin/python tools/fuzz_seeds.py $(FUZZ)/seeds
	touch $@

fuzz-smoke: $(FUZZ)/fuzz_image $(FUZZ)/fuzz_scene $(FUZZ)/seeds/.ok
	@for t in image scene; do mkdir -p $(FUZZ)/corpus/$$t; \
	  if ! $(FUZZ)/fuzz_$$t -max_total_time=$(FUZZ_SECONDS) -rss_limit_mb=2048 -timeout=10 -print_final_stats=1 \
	       -artifact_prefix=$(FUZZ)/crash_$$t- $(FUZZ)/corpus/$$t $(FUZZ)/seeds/$$t > $(FUZZ)/fuzz_$$t.log 2>&1; then \
	    tail -60 $(FUZZ)/fuzz_$$t.log; echo "fuzz_$$t FAILED: input in $(FUZZ)/crash_$$t-*"; exit 1; fi; \
	  echo "fuzz_$$t: $$(grep -o 'Done [0-9]* runs in [0-9]* second(s)' $(FUZZ)/fuzz_$$t.log), no failure"; done

sanitize: $(FUZZ)/fuzz_image $(FUZZ)/fuzz_scene $(FUZZ)/selftest $(FUZZ)/seeds/.ok
	@for t in image scene; do mkdir -p $(FUZZ)/corpus/$$t; \
	  if ! $(FUZZ)/fuzz_$$t -runs=0 $(FUZZ)/seeds/$$t $(FUZZ)/corpus/$$t > $(FUZZ)/replay_$$t.log 2>&1; then \
	    tail -60 $(FUZZ)/replay_$$t.log; exit 1; fi; \
	  echo "fuzz_$$t: seeds and corpus replayed under ASan/UBSan, no failure"; done
	$(FUZZ)/selftest
	$(MAKE) --no-print-directory sanitize-binding

.PHONY: sanitize-binding
sanitize-binding: $(FUZZ)/module/.ok
	ASAN_OPTIONS=detect_leaks=0:abort_on_error=1 LD_PRELOAD=$$($(CLANG) -print-file-name=libclang_rt.asan-x86_64.so) \
	  PYTHONPATH=$(FUZZ)/module $(V313)/bin/python -m pytest -q -s -p no:cacheprovider --noconftest \
	  tests/test_binding_input.py
