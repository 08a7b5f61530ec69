"""Build a controller by name, with its tuning from a ``[controller.<name>]`` config table.

=================  ==========================================  ===========================
name               class (module)                              keys of ``[controller.<name>]``
=================  ==========================================  ===========================
pi                 PIController (pi)                           bandwidth (5 rad/s), damping,
                                                               proportional_gain,
                                                               integral_gain, tracking_time
stiff-pi           PIController, stiff tuning (pi)             as ``pi`` (bandwidth 20 rad/s)
softspeed          SoftSpeedController (softspeed)             impedance, impedance_factor,
                                                               frequency, tracking_time
torque-feedback    TorqueFeedbackController (torque_feedback)  impedance, impedance_factor,
                                                               highpass_frequency,
                                                               speed_bandwidth, tracking_time
ztorque            ZTorqueController (ztorque)                 highpass_frequency,
                                                               speed_bandwidth, tracking_time
lqr                LQRController (lqr)                         twist_scale,
                                                               drive_speed_scale,
                                                               bit_speed_scale,
                                                               integral_scale, torque_scale,
                                                               tracking_time
mpc                MPCController (mpc)                         horizon, move_block, solver,
                                                               estimator,
                                                               process_noise_torque,
                                                               measurement_noise,
                                                               twist_scale,
                                                               drive_speed_scale,
                                                               bit_speed_scale, torque_scale
=================  ==========================================  ===========================

Units and meanings are in each options class (:class:`~.pi.PIOptions`,
:class:`~.softspeed.SoftSpeedOptions`, :class:`~.torque_feedback.TorqueFeedbackOptions`,
:class:`~.lqr.LQRWeights`, :class:`~.mpc.MPCOptions`).  Unknown names and keys are
:class:`~drillctl.errors.ConfigError` naming the allowed set.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import Any

from ..errors import ConfigError
from ..parameters import DrillstringParameters, DriveParameters, LumpedParameters
from ..tables import check_keys, field_names
from .base import Controller
from .lqr import LQRWeights
from .mpc import MPC_WEIGHT_KEYS, MPCOptions
from .pi import PIOptions
from .softspeed import SoftSpeedOptions
from .torque_feedback import TorqueFeedbackOptions
from .ztorque import ZTorqueOptions

__all__ = ["CONTROLLER_NAMES", "controller_keys", "make_controller"]

# The keys of each [controller.NAME] table are the fields of the options class it builds
# (the MPC's weights are flattened into its table).
_KEYS: dict[str, tuple[str, ...]] = {
    "pi": field_names(PIOptions),
    "stiff-pi": field_names(PIOptions),
    "softspeed": field_names(SoftSpeedOptions),
    "torque-feedback": field_names(TorqueFeedbackOptions),
    "ztorque": field_names(ZTorqueOptions),
    "lqr": field_names(LQRWeights),
    "mpc": (*(k for k in field_names(MPCOptions) if k != "weights"), *MPC_WEIGHT_KEYS),
}

CONTROLLER_NAMES = tuple(_KEYS)
"""Names accepted by :func:`make_controller`."""


def controller_keys(name: str) -> tuple[str, ...]:
    """The keys allowed in ``[controller.<name>]``."""
    _check_name(name)
    return _KEYS[name]


def _check_name(name: str) -> None:
    if name not in _KEYS:
        raise ConfigError(f"controller = {name!r}: expected one of {', '.join(CONTROLLER_NAMES)}")


def _table(name: str, config_table: Mapping[str, Any] | None) -> dict[str, Any]:
    if config_table is None:
        return {}
    if not isinstance(config_table, Mapping):
        raise ConfigError(
            f"[controller] must be a table of [controller.<name>] tables, found {config_table!r}"
        )
    check_keys(
        (f"controller.{k}" for k in config_table),
        [f"controller.{n}" for n in CONTROLLER_NAMES],
        "[controller]",
        tables=True,
    )
    for key, sub in config_table.items():
        if not isinstance(sub, Mapping):
            raise ConfigError(
                f"[controller.{key}] must be a table of key = value pairs, found {sub!r}"
            )
    table = dict(config_table.get(name, {}))
    check_keys(table, _KEYS[name], f"controller.{name}")
    return table


def _build(name: str) -> Callable[..., Controller]:
    from . import lqr, mpc, pi, softspeed, torque_feedback, ztorque

    def make_pi(params: Any, drive: DriveParameters, table: dict[str, Any], T: float) -> Controller:
        default = 20.0 if name == "stiff-pi" else 5.0
        tuning = pi.PIOptions(**table).tuning(drive, default_bandwidth=default)
        return pi.PIController(tuning, drive, sample_time=T)

    def make_softspeed(
        params: Any, drive: DriveParameters, table: dict[str, Any], T: float
    ) -> Controller:
        return softspeed.SoftSpeedController(
            params, drive, softspeed.SoftSpeedOptions(**table), sample_time=T
        )

    def make_tf(params: Any, drive: DriveParameters, table: dict[str, Any], T: float) -> Controller:
        return torque_feedback.TorqueFeedbackController(
            params, drive, torque_feedback.TorqueFeedbackOptions(**table), sample_time=T
        )

    def make_zt(params: Any, drive: DriveParameters, table: dict[str, Any], T: float) -> Controller:
        return ztorque.ZTorqueController(
            params, drive, ztorque.ZTorqueOptions(**table), sample_time=T
        )

    def make_lqr(
        params: Any, drive: DriveParameters, table: dict[str, Any], T: float
    ) -> Controller:
        return lqr.LQRController(params, drive, lqr.LQRWeights(**table), sample_time=T)

    def make_mpc(
        params: Any, drive: DriveParameters, table: dict[str, Any], T: float
    ) -> Controller:
        weights = {k: table.pop(k) for k in MPC_WEIGHT_KEYS if k in table}
        if "measurement_noise" in table:
            mn = table["measurement_noise"]
            if not isinstance(mn, list | tuple):
                raise ConfigError(
                    f"measurement_noise = {mn!r}: expected a list of four standard deviations "
                    "(N·m, rad/s, rad/s, rad)"
                )
            table["measurement_noise"] = tuple(mn)
        opts = mpc.MPCOptions(weights=dataclasses.replace(lqr.LQRWeights(), **weights), **table)
        return mpc.MPCController(params, drive, opts, sample_time=T)

    return {
        "pi": make_pi,
        "stiff-pi": make_pi,
        "softspeed": make_softspeed,
        "torque-feedback": make_tf,
        "ztorque": make_zt,
        "lqr": make_lqr,
        "mpc": make_mpc,
    }[name]


def make_controller(
    name: str,
    lumped: DrillstringParameters | LumpedParameters,
    drive: DriveParameters,
    config_table: Mapping[str, Any] | None = None,
    *,
    sample_time: float = 0.01,
) -> Controller:
    """Build the controller ``name`` for a plant and a drive.

    Parameters
    ----------
    name : str
        One of :data:`CONTROLLER_NAMES`: ``pi``, ``stiff-pi``, ``softspeed``,
        ``torque-feedback``, ``ztorque``, ``lqr``, ``mpc``.
    lumped : LumpedParameters or DrillstringParameters
        The plant.  The default impedance of ``softspeed`` and ``torque-feedback``
        (``impedance = "pipe"``, ``I_p sqrt(G ρ)``) needs the
        :class:`DrillstringParameters`; with only LumpedParameters set
        ``impedance = "lumped"`` or a value (``ztorque`` always uses the pipe's).  With a
        distributed pipe (``pipe_elements > 1``) the model-based designs use the reduced
        one-mode model (:func:`~.softspeed.design_lumped`) and the stick–slip mode of the
        chain.
    drive : DriveParameters
        Drive inertia and loss (model-based tunings) and the torque/rate limits.
    config_table : mapping, optional
        The ``[controller]`` table of a config (``Config.controller``): sub-tables
        ``[controller.<name>]`` of tuning keys (see the module docstring).  Only the
        sub-table of ``name`` is used; all are checked for unknown names and keys.
    sample_time : float
        Controller period T (s), default 10 ms.

    Returns
    -------
    Controller
        ``pi``, ``stiff-pi``, ``softspeed``, ``torque-feedback``, ``ztorque``, ``lqr`` are
        :class:`~.base.LinearLawController` (``discrete_law()``, ``as_statespace()``);
        ``mpc`` is an :class:`~.mpc.MPCController` (by default with the compiled QP,
        ``compiled_law()``, run inside the compiled loop; with a casadi solver stepped
        from Python).
    """
    if not isinstance(name, str):
        raise ConfigError(f"controller = {name!r}: expected one of {', '.join(CONTROLLER_NAMES)}")
    _check_name(name)
    if not isinstance(lumped, DrillstringParameters | LumpedParameters):
        raise ConfigError(
            f"lumped = {type(lumped).__name__}: expected LumpedParameters or DrillstringParameters"
        )
    if not isinstance(drive, DriveParameters):
        raise ConfigError(f"drive = {type(drive).__name__}: expected DriveParameters")
    if (
        not isinstance(sample_time, int | float)
        or isinstance(sample_time, bool)
        or not 0 < sample_time < float("inf")
    ):
        raise ConfigError(f"sample_time = {sample_time!r}: expected a finite period > 0 s")
    table = _table(name, config_table)
    try:
        return _build(name)(lumped, drive, table, float(sample_time))
    except TypeError as exc:  # a value of the wrong type reaching a dataclass
        raise ConfigError(f"[controller.{name}]: {exc}") from None
