# hammerlab — `make off_policy` runs the main job, `make test` runs the tests.
# Every target installs what it needs first (`deps`: Debian packages, assets).

CARGO ?= cargo
JOBS ?= 2
BIN := target/release/hammerlab
APT_PKGS := libmujoco-dev libmujoco2.2.2 libosmesa6-dev ffmpeg fonts-dejavu-core
ARGS ?=
HOMEWORKS := cs224r-hw2-2026 cs224r-hw2-2025 csci699-hw2 fetch-her

.PHONY: deps apt assets fast-physics physics-assets build analysis test gridworld off_policy ppo policy_iteration a2c her demos render bench mpc mutants $(HOMEWORKS)

# PHYSICS=fast (any target): MuJoCo 2.2.2's own AVX build from the PyPI wheel
# instead of Debian's, fetched by `make fast-physics` into assets/physics/
# (docs/physics.md). The binary is the same; the loader picks the library.
PHYSICS ?= debian
ifeq ($(PHYSICS),fast)
export HAMMERLAB_PHYSICS := fast
export LD_LIBRARY_PATH := $(CURDIR)/assets/physics$(if $(LD_LIBRARY_PATH),:$(LD_LIBRARY_PATH))
FAST_DEP := physics-assets
else ifneq ($(PHYSICS),debian)
$(error PHYSICS=$(PHYSICS): choose debian (the default) or fast)
endif

deps: apt assets $(FAST_DEP)

# Install missing Debian packages (quiet and quick when all are present).
apt:
	@missing=""; for p in $(APT_PKGS); do \
	  dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q "ok installed" || missing="$$missing $$p"; \
	done; \
	python3 -m pip --version >/dev/null 2>&1 || missing="$$missing python3-pip"; \
	if [ -n "$$missing" ]; then \
	  echo "make deps: installing$$missing"; \
	  SUDO=""; [ "$$(id -u)" = 0 ] || SUDO=sudo; \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq --no-install-recommends $$missing >/dev/null \
	    || { echo "make deps: apt-get install$$missing failed" >&2; exit 1; }; \
	fi

# The scenes: Meta-World's hammer, Gymnasium-Robotics' Fetch and Shadow hand,
# dm-control's quadruped (PyPI wheels checked against pinned sha256s; assets/README.md).
assets:
	@bash assets/fetch.sh

# The fast physics library (opt-in): the mujoco==2.2.2 wheel's libmujoco.so.2.2.2, sha256-pinned.
physics-assets:
	@bash assets/fetch.sh physics

fast-physics: physics-assets
	@echo "fast physics: assets/physics/libmujoco.so.2.2.2; use it with PHYSICS=fast (make) or HAMMERLAB_PHYSICS=fast (hammerlab)"

build: deps
	$(CARGO) build --release -j$(JOBS)

# hammerlab-analysis (polars, plotters): `hammerlab summary` and `hammerlab plot`.
# A separate workspace member, so `build` and the training jobs never compile polars.
analysis: deps
	$(CARGO) build --release -j$(JOBS) -p hammerlab-analysis

# The training crate's tests, then the analysis crate's. Two invocations, not
# --workspace: a workspace build unifies features across both crates, so its
# artifacts would match neither `build` nor `analysis` and polars and candle
# would each be compiled twice.
# The analysis binary first: the SLURM sweep test runs `hammerlab summary` on its jobs.
# The fast physics library too: tests/it/physics.rs runs both libraries.
test: deps physics-assets
	$(CARGO) build --release -j$(JOBS) -p hammerlab-analysis
	$(CARGO) test --release -j$(JOBS)
	$(CARGO) test --release -j$(JOBS) -p hammerlab-analysis

# A whole homework, every run its handout asks for (3 seeds per setting), and
# its report in results/homework/NAME/README.md: make csci699-hw2 ARGS="seeds=5".
# Rerunning continues it (docs/homework.md).
$(HOMEWORKS): build analysis
	$(BIN) homework $@ $(ARGS)

gridworld: build
	$(BIN) --config gridworld $(ARGS)

off_policy: build
	$(BIN) --config off_policy $(ARGS)

ppo: build
	$(BIN) --config on_policy $(ARGS)

policy_iteration: build
	$(BIN) --config policy_iteration $(ARGS)

a2c: build
	$(BIN) --config a2c $(ARGS)

her: build
	$(BIN) --config her $(ARGS)

# Predictive-sampling MPC (CS224R 2025 Problem 1): make mpc ARGS="task=quadruped save_video=true"
mpc: build
	$(BIN) --config mpc $(ARGS)

demos: build
	$(BIN) demos $(ARGS)

render: build
	$(BIN) render --policy expert $(ARGS)

bench: build
	$(BIN) bench env
	$(BIN) bench learner
	$(BIN) bench rollout

# Sweeps (README "Sweeps"): make sweep CONFIG=gridworld ARGS="'seed=range(1,4)' alpha=0.1,0.2"
CONFIG ?= off_policy
.PHONY: sweep slurm

sweep: build
	$(BIN) --config $(CONFIG) -m $(ARGS)

# Mutation testing of the learning code (cargo-mutants; not part of `test`:
# about an hour per group on 2 cores): make mutants GROUP="a2c mpc"
# (docs/testing.md, "Mutation testing"; tests/mutants.sh --list for the groups).
GROUP ?=
mutants: deps
	@bash tests/mutants.sh $(GROUP)

# A single-node SLURM cluster on this machine (for `--launcher slurm` and its test; root or sudo).
slurm:
	@bash tests/slurm_setup.sh
