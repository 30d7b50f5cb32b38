"""Control layer (paper §IV.B): power management (PLA → commands), open-loop schedules,
the controller design tool (gain-scheduled PI from the PWLM, checked with python-control),
the GTF FADEC with its Min/Max limit logic and anti-windup, the tail-fan speed controller,
the limits, and the closed loop around the STARC-ABL plant.

May import every layer up to solvers/.
"""
