"""The run every lockstep segment of the VM bench uses (:mod:`hil.bench.vcan`,
:mod:`hil.bench.ecu_compare`). Standard library only: the guest imports it."""

SEGMENT_RUN = ("barcelona-straight", 0.4, 0.6)  # scenario, hold, duration: 10 000 cycles
