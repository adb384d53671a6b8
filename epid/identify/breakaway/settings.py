"""The constants of the breakaway search (module docstring of :mod:`epid.identify.breakaway`)."""

REST_WINDOW = 0.2  # s, length of the window that tests for rest
CONFIRM = 1.0  # s, time within which a motion must reach 3 h
FORCE_WINDOW = 0.3  # s, line through the force before the onset
RATE_WINDOW = 0.3  # s, line through the commands before the onset
RISING_RATE = 0.005  # V/s, a command rising faster than this is "ramping"
LAG_WARN = 0.02  # V, warn when rate * T_p exceeds this
STUCK_SHARE = 0.25  # a chamber pressure rising by less than this share of the curve's: stuck
STUCK_MIN_RISE = 5e4  # Pa, the curve's rise over the ramp from which the check is made
END_MARGIN = 1e-3  # m, closer than this to 0 or the stroke is "at the end stop"
_CP_POINTS = 200  # onsets on the first grid of the change-point search
