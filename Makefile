# Thin targets; the work is done by the `porpoise` command and pytest.
# Every target depends on `setup`, which creates .venv and installs the project into it.
VENV      ?= .venv
PY        := $(VENV)/bin/python
PORPOISE  := $(VENV)/bin/porpoise
STAMP     := $(VENV)/.installed
# The run of `make hil` and `make cosim`: porpoise's own default (hil/config/defaults.py: a
# ramp across the porpoising onset, seconds with vcan, about 6 minutes in the VM). Each of
# these is passed on only when set, e.g. `make hil SCENARIO=baku-lap DURATION=20`;
# The laser design is the shipped one: `make hil SENSORS=acc,pot` runs the study's instead.
SCENARIO  ?=
DURATION  ?=
HOLD      ?=
MODE      ?=
ECU       ?=
SENSORS   ?=
RUN_ARGS   = $(if $(SCENARIO),--scenario $(SCENARIO)) $(if $(DURATION),--duration $(DURATION)) \
             $(if $(HOLD),--hold $(HOLD)) $(if $(SENSORS),--sensors $(SENSORS))

.PHONY: setup vcan-ready vcan-ready-vm test test-vcan lint hil hil-vm cosim check report bench campaign pil clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	@sh scripts/ensure-venv.sh $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	@touch $@

# vcan0's route made ready first, with the system's python3 (hil/vcan/ready.py, the door's
# decision): on the VM route what needs no root (virtme-ng, the kernel, in ~/.cache/porpoise-vm)
# installs itself for any user, root installs everything, and a user who lacks a system package
# gets one line with the exact sudo command and exit 2, before the venv or anything else.
vcan-ready:
	@python3 -m hil.vcan.ready

vcan-ready-vm:
	@python3 -m hil.vcan.ready --vm always

# pytest exits 5 when it collected no test: that is a failure of the suite, not a pass.
# The SocketCAN tests run alone afterwards: they boot a VM where the kernel has no CAN,
# and sharing the two cores with the parallel suite slows both down.
test: vcan-ready setup
	$(PY) -m pytest -n auto -m "not vcan"
	$(PY) -m pytest -m vcan

test-vcan: vcan-ready setup
	$(PY) -m pytest -m vcan

# cppcheck with its MISRA C:2012 addon on the C firmware (installed with apt-get when missing
# and root); the deviations kept, with their reasons: docs/firmware.md.
lint: setup
	$(PY) -m ruff check .
	$(PY) -m mypy
	$(PY) -m firmware.lint

# The main job: ECU and plant as two processes over SocketCAN vcan0 (inside a throwaway
# VM where the kernel has no CAN), closed loop beside open loop, out/hil/latest/.
# `make hil ECU=c` runs the C firmware's own ECU executable instead of the model's node.
HIL_ARGS = $(RUN_ARGS) $(if $(MODE),--mode $(MODE)) $(if $(ECU),--ecu-impl $(ECU))
# `make hil INJECT=drop:4` (or any fault of `porpoise faults --help`, docs/faults.md) runs that
# one fault through the fault layer on vcan0 instead, and judges the reaction.
INJECT    ?=
hil: vcan-ready setup
	$(if $(INJECT),$(PORPOISE) faults --channel vcan0 --only '$(INJECT)',$(PORPOISE) hil $(HIL_ARGS))

hil-vm: vcan-ready-vm setup
	$(PORPOISE) hil $(HIL_ARGS) --vm always

# The in-process co-simulation alone (no CAN), fast.
cosim: setup
	$(PORPOISE) cosim $(RUN_ARGS)

# Offline firmware checks: discretisation, quantisation, overflow, fixed vs float; then
# robustness as a gate (docs/laser.md): the campaign over the issue's scenario mix, 1 000
# samples (about 4-15 minutes on 2 cores, resumable in out/check/), on the shipped laser
# design; the study's design's checks too, with its Bode plot (it fails the gate: a third of
# its cars stall, so the gate is not run on it here).
check: setup
	$(PORPOISE) check
	$(PORPOISE) check --sensors acc,pot --plot out/check/controller_bode.png
	$(PORPOISE) check --robust

# The study's chapter 3 reproduced, every lap and straight: out/report/index.html with PNG
# figures and computed verdicts (docs/report.md).
report: setup
	$(PORPOISE) report

bench: setup
	$(PORPOISE) bench

# The C firmware on an emulated Cortex-M4 (QEMU mps2-an386), bit for bit against the model and
# the host build, with its size, stack and instructions per frame (docs/firmware.md); the
# cross tools and QEMU are installed with apt-get when missing and root.
pil: setup
	$(PORPOISE) pil

# Monte Carlo robustness of the nominal firmware on perturbed plants (docs/campaign.md);
# resumable: rerunning continues in out/campaign. E.g. CAMPAIGN_ARGS="--vary k_s=10,k_t=10".
CAMPAIGN_ARGS ?=
campaign: setup
	$(PORPOISE) campaign $(CAMPAIGN_ARGS)

clean:
	rm -rf $(VENV) out .pytest_cache .mypy_cache .ruff_cache
