"""The half-car's runs (docs/half-car.md): open loop (:mod:`hil.half.simulation`, its
metrics and plots) and in closed loop with its float MIMO design
(:mod:`hil.half.closed_loop`)."""
