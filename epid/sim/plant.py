r"""The "sim plant": a nonlinear model of the drive, richer than the linear tuning model.

Its job is to check the controller honestly, so it keeps what the linear model of Eq. 10
leaves out: the valves' dead zone, saturation and hysteresis, stiction, the end stops,
the air's compressibility and the sensors' noise and quantisation.

States (SI units)
-----------------
``x`` [m] piston position (0 .. stroke), ``v`` [m/s] velocity, ``stuck`` (bool, stiction),
``p_A``, ``p_B`` [Pa] relative chamber pressures, ``z_A``, ``z_B`` [V] play-operator states
of the two valves, plus a short buffer of past commands for the valves' transport delay.

Equations, per integration step ``h``
-------------------------------------
1. DAC: ``u_i = clip(dac_i, 0, 4095) * K_DA``, clipped to the valve's 0..5 V input; held
   over the sample period ``T`` (zero-order hold); the valve sees it ``valve_delay`` later.
2. Valve static curve (``epid.valve``): ``z_i = clip(z_i, u_i - w/2, u_i + w/2)`` (play
   operator), set pressure ``p*_i = f(z_i + w/2)`` (dead zone, slope, saturation).
3. Valve lag, Eq. 8, integrated exactly for a held set pressure::

       p_i <- p*_i + (p_i - p*_i) exp(-h / T_p)

4. Piston, Eq. 1 with the Stribeck friction of Eq. 2 and true stiction::

       m dv/dt = A (p_A - p_B) + F_ext - F_f(v)
       F_f(v)  = [F_c + (F_s - F_c) exp(-|v/v_s|^delta) + k_f |v|] sgn(v)

   While stuck, ``v = 0`` exactly and the piston stays put as long as
   ``|A (p_A - p_B) + F_ext| <= F_s`` (no creep). Above it, the piston breaks away in the
   direction of the force. Friction may differ by direction (``[friction]`` ``F_s_asym``,
   ``F_c_asym``): towards +x F_s and F_c are ``F_s + F_s_asym`` and ``F_c + F_c_asym``,
   towards -x the differences (0 by default: the same floating-point operations as
   without the option). Sliding uses semi-implicit Euler: the viscous term implicitly
   (``v+ = (v + h (F - F_cs(v)) / m) / (1 + h k_f / m)``), then ``x+ = x + h v+``. When the
   velocity reaches or crosses zero the piston sticks again (v = 0), and breaks away on the
   next step only if the force exceeds F_s.
   End stops at 0 and the stroke are inelastic: the piston stops there (v = 0, stuck); it
   leaves the stop only when the force pulls it away by more than F_s. No energy is created.
5. Chamber compressibility, the first term of Eq. 4, exactly for an isothermal volume change
   (``(p + p_0) V`` constant while the piston moves)::

       V_A = V_dead + A x,  V_B = V_dead + A (stroke - x)
       p_A <- (p_A + p_0) V_A(x) / V_A(x+) - p_0       (and likewise for B)

   The valves then refill or vent the chambers through step 3 (the lag). ``V_dead`` is the
   dead volume of each chamber (end caps, fittings, tubing); the paper's V is the swept
   volume A * stroke.

Sensors, read once per sample ``T`` (:meth:`Drive.measure`)
-----------------------------------------------------------
- Position: potentiometer ``K_m x`` [V] plus white noise ``pot_noise`` [V rms], 12-bit ADC
  ``adc = clip(floor(K_AD u + 0.5), 0, 4095)`` (one count is 1/(K_m K_AD) = 0.244 mm).
- Pressures: the valve's chatter (band-limited noise, a band-pass biquad centred at
  ``chatter_hz`` of ``chatter`` Pa rms) is added to the chamber pressure, the transducer line
  of Eq. 9 gives the voltage ``u_p = (p - offset) / gain``, white noise ``up_noise`` [V rms] is
  added and the ADC quantises it at 1/K_AD (4.88 mV, about 1.2 kPa).

Integration: fixed step ``h = dt`` (1 ms = T/10 by default), the order above, in plain
floating point so that the C port (``epid export-c``) agrees to rounding. Noise comes from
``epid.sim.noise`` (SplitMix64 counters and Box-Muller), deterministic for a given seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from epid.laws.common import ADC_MAX, DAC_MAX, U_MAX  # 12-bit converters, 0..5 V valves
from epid.params import Project
from epid.sim import noise as _noise
from epid.valve import Curve

# noise streams
_S_POT, _S_CH_A, _S_CH_B, _S_UP_A, _S_UP_B = range(5)
_BLOCK = 4096


@dataclass(frozen=True)
class SimConfig:
    """Settings of the simulator that are not properties of the drive.

    dt : float, s             largest integration step (:func:`integration_step`: dt itself
                              when T is a whole multiple of it, else the step that divides T)
    valve_delay : float, s    transport delay of the valves (command -> outlet), whole dt
    V_dead : float, m^3       dead volume of each chamber
    noise : bool              sensor noise and chatter on (False: only quantisation)
    seed : int                noise seed
    pot_noise : float, V      potentiometer noise, rms
    chatter : float, Pa       valve pressure chatter, rms
    chatter_hz : float, Hz    centre of the chatter band (limited to 0.3 of the sample rate)
    chatter_q : float         quality factor of the chatter band-pass
    up_noise : float, V       transducer white noise, rms
    clamp_x : float or None, m  piston locked at this position (pressure tests)
    sample_time : float or None, s  sensor/DAC period; None: the project's T
    """

    dt: float = 1e-3
    valve_delay: float = 0.01
    V_dead: float = 5e-6
    noise: bool = True
    seed: int = 0
    pot_noise: float = 1e-3
    chatter: float = 3e3
    chatter_hz: float = 25.0
    chatter_q: float = 2.0
    up_noise: float = 1e-3
    clamp_x: float | None = None
    sample_time: float | None = None


def integration_step(T: float, dt: float) -> tuple[float, int]:
    """The integration step and the number of steps in a sample period.

    Parameters
    ----------
    T : float, s
        The sample period (the DAC holds its counts for T).
    dt : float, s
        The largest integration step (:attr:`SimConfig.dt`).

    Returns
    -------
    h : float, s
        ``dt`` when T is a whole multiple of it (the paper's 10 ms in steps of 1 ms,
        unchanged), else ``T / n``, the largest step below ``dt`` that divides T: a
        rig's 2.5 ms in 3 steps of 0.833 ms, 0.1 ms in one step (a T that was not a
        multiple of 1 ms was a ValueError traceback in export-c and every simulation).
    n_sub : int
        Steps per sample, ``T / h``.
    """
    n = round(T / dt)
    if n >= 1 and abs(n * dt - T) <= 1e-12 * T:
        return dt, n
    n = max(1, math.ceil(T / dt))
    return T / n, n


class Drive:
    """The simulated drive: hold DAC counts for one sample with :meth:`advance`,
    read the sensors with :meth:`measure`.

    Parameters
    ----------
    project : Project   the drive's parameters (SI); the valve curve is ``project.valve``
    loaded : bool       with the load mass m_L and ``friction.loaded``
    config : SimConfig  integration and noise settings
    x0 : float, m       initial position (default: mid-stroke)
    F_ext : float, N    constant external force on the slider (+ towards +x)
    """

    def __init__(
        self,
        project: Project,
        loaded: bool = False,
        config: SimConfig | None = None,
        x0: float | None = None,
        F_ext: float = 0.0,
    ) -> None:
        cfg = config or SimConfig()
        pl = project.plant
        self.project, self.loaded, self.config = project, loaded, cfg
        self.T = cfg.sample_time if cfg.sample_time is not None else pl.T
        self.h, self.n_sub = integration_step(self.T, cfg.dt)
        fr = project.friction(loaded)
        self.m = project.moving_mass(loaded)
        self.A, self.L, self.p0, self.ps = pl.A, pl.stroke, pl.p_0, pl.p_s
        self.F_s, self.F_c, self.v_s, self.delta, self.k_f = (
            fr.F_s,
            fr.F_c,
            fr.v_s,
            fr.delta,
            pl.k_f,
        )
        # per direction (+x, -x); with no asymmetry these are F_s, F_c and F_s - F_c exactly
        self.F_s_p, self.F_s_n = fr.F_s + fr.F_s_asym, fr.F_s - fr.F_s_asym
        self.F_c_p, self.F_c_n = fr.F_c + fr.F_c_asym, fr.F_c - fr.F_c_asym
        self.dF_p, self.dF_n = self.F_s_p - self.F_c_p, self.F_s_n - self.F_c_n
        self.curve = Curve.from_valve(project.valve)
        self.alpha = math.exp(-self.h / project.pressure.T_p)
        self.K_DA, self.K_AD, self.K_m = pl.K_DA, pl.K_AD, pl.K_m
        self.gain, self.offset = project.transducer.gain, project.transducer.offset
        self.F_ext = F_ext
        # state
        self.n = 0  # samples advanced; t = n * T (no drift from repeated addition)
        self.t = 0.0
        self.x = 0.5 * self.L if x0 is None else float(x0)
        if cfg.clamp_x is not None:
            self.x = float(cfg.clamp_x)
        if not 0.0 <= self.x <= self.L:
            raise ValueError(f"initial position {self.x} m is outside the stroke 0..{self.L} m")
        self.v = 0.0
        self.stuck = True
        self.p_A = self.p_B = 0.0
        hw = 0.5 * self.curve.width
        self.z_A = self.z_B = -hw  # play state of a valve that has been at 0 V
        self.n_delay = round(cfg.valve_delay / self.h)
        self._buf_A = [0.0] * (self.n_delay + 1)
        self._buf_B = [0.0] * (self.n_delay + 1)
        self._ibuf = 0
        self.u_A = self.u_B = 0.0
        # sensors
        self._k = 0  # sample counter (noise index)
        self._blk: np.ndarray | None = None
        fs = 1.0 / self.T
        f0 = min(cfg.chatter_hz, 0.3 * fs)
        self._bq = _noise.bandpass_coefficients(f0, cfg.chatter_q, fs)
        self._bq_scale = cfg.chatter / _noise.bandpass_rms_gain(self._bq)
        self._bq_state = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # x1,x2,y1,y2 for A then B

    # ------------------------------------------------------------------ actuation
    def dac_to_volt(self, dac: int) -> float:
        """The valve command [V] for a DAC count (clamped to the DAC and 0..5 V)."""
        dac = min(max(int(dac), 0), DAC_MAX)
        return min(dac * self.K_DA, U_MAX)

    def advance(self, dac_A: int, dac_B: int) -> None:
        """Hold the two DAC counts for one sample period T (``n_sub`` steps of ``dt``)."""
        uA = self.dac_to_volt(dac_A)
        uB = self.dac_to_volt(dac_B)
        self.u_A, self.u_B = uA, uB
        curve = self.curve
        rising = curve.rising
        hw = 0.5 * curve.width
        alpha = self.alpha
        h, m, A, L, p0, ps = self.h, self.m, self.A, self.L, self.p0, self.ps
        v_s, delta, k_f = self.v_s, self.delta, self.k_f
        F_s_p, F_s_n, F_c_p, F_c_n = self.F_s_p, self.F_s_n, self.F_c_p, self.F_c_n
        dF_p, dF_n = self.dF_p, self.dF_n
        damp = 1.0 / (1.0 + h * k_f / m)
        h_m = h / m
        V_dead = self.config.V_dead
        clamped = self.config.clamp_x is not None
        x, v, stuck, pA, pB, zA, zB = (
            self.x,
            self.v,
            self.stuck,
            self.p_A,
            self.p_B,
            self.z_A,
            self.z_B,
        )
        bufA, bufB, ib, nb = self._buf_A, self._buf_B, self._ibuf, self.n_delay + 1
        F_ext = self.F_ext
        p_lo = -0.95 * p0
        for _ in range(self.n_sub):
            # 1. transport delay (ring buffer of nb = n_delay + 1 entries)
            bufA[ib] = uA
            bufB[ib] = uB
            ib = (ib + 1) % nb
            udA = bufA[ib]
            udB = bufB[ib]
            # 2. play operator and static curve
            if zA < udA - hw:
                zA = udA - hw
            elif zA > udA + hw:
                zA = udA + hw
            if zB < udB - hw:
                zB = udB - hw
            elif zB > udB + hw:
                zB = udB + hw
            sA = rising(zA + hw)
            sB = rising(zB + hw)
            # 3. valve lag, exact for a held set pressure
            pA = sA + (pA - sA) * alpha
            pB = sB + (pB - sB) * alpha
            if clamped:
                continue
            # 4. piston with stiction
            F = A * (pA - pB) + F_ext
            if stuck:
                if F > F_s_p and x < L:
                    stuck = False
                    d = 1.0
                elif F < -F_s_n and x > 0.0:
                    stuck = False
                    d = -1.0
                else:
                    continue  # held by static friction (or by the end stop)
            else:
                d = 1.0 if v > 0.0 else -1.0
            av = v if v > 0.0 else -v
            if d > 0.0:
                F_cs = F_c_p + dF_p * math.exp(-((av / v_s) ** delta))
            else:
                F_cs = -(F_c_n + dF_n * math.exp(-((av / v_s) ** delta)))
            v_new = (v + h_m * (F - F_cs)) * damp
            if v_new * d <= 0.0:  # velocity reached zero: stick
                v_new = 0.0
                stuck = True
            x_new = x + h * v_new
            if x_new <= 0.0:
                x_new, v_new, stuck = 0.0, 0.0, True
            elif x_new >= L:
                x_new, v_new, stuck = L, 0.0, True
            # 5. isothermal compressibility of both chambers
            VA0 = V_dead + A * x
            VA1 = V_dead + A * x_new
            VB0 = V_dead + A * (L - x)
            VB1 = V_dead + A * (L - x_new)
            pA = (pA + p0) * VA0 / VA1 - p0
            pB = (pB + p0) * VB0 / VB1 - p0
            if pA < p_lo:
                pA = p_lo
            elif pA > ps:
                pA = ps
            if pB < p_lo:
                pB = p_lo
            elif pB > ps:
                pB = ps
            x, v = x_new, v_new
        self.x, self.v, self.stuck, self.p_A, self.p_B, self.z_A, self.z_B = (
            x,
            v,
            stuck,
            pA,
            pB,
            zA,
            zB,
        )
        self._ibuf = ib
        self.n += 1
        self.t = self.n * self.T

    # -------------------------------------------------------------------- sensors
    def _noise_row(self) -> np.ndarray:
        j = self._k % _BLOCK
        if j == 0 or self._blk is None:
            start = self._k - j
            seed = self.config.seed
            self._blk = np.stack([_noise.normal(seed, s, start, _BLOCK) for s in range(5)], axis=1)
        return self._blk[j]

    def measure(self) -> tuple[int, float, float]:
        """Read the sensors now: (position ADC count, up_A [V], up_B [V])."""
        cfg = self.config
        if cfg.noise:
            n_pot, n_cA, n_cB, n_uA, n_uB = self._noise_row().tolist()
        else:
            n_pot = n_cA = n_cB = n_uA = n_uB = 0.0
        self._k += 1
        u_pot = self.K_m * self.x + cfg.pot_noise * n_pot
        adc = min(max(math.floor(self.K_AD * u_pot + 0.5), 0), ADC_MAX)
        b0, b1, b2, a1, a2 = self._bq
        s = self._bq_state
        chat = []
        for i, w in ((0, n_cA), (4, n_cB)):
            x1, x2, y1, y2 = s[i], s[i + 1], s[i + 2], s[i + 3]
            y = b0 * w + b1 * x1 + b2 * x2 - a1 * y1 - a2 * y2
            s[i], s[i + 1], s[i + 2], s[i + 3] = w, x1, y, y1
            chat.append(self._bq_scale * y)
        up = []
        for p, c, n in ((self.p_A, chat[0], n_uA), (self.p_B, chat[1], n_uB)):
            u = (p + c - self.offset) / self.gain + cfg.up_noise * n
            q = min(max(math.floor(self.K_AD * u + 0.5), 0), ADC_MAX)
            up.append(q / self.K_AD)
        return adc, up[0], up[1]

    def adc_to_x(self, adc: int) -> float:
        """Position [m] for an ADC count."""
        return adc / (self.K_m * self.K_AD)
