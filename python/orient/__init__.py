"""orient — IMU orientation estimation (AHRS) with a C++ core.

Conventions (everywhere in this package):

* Quaternions are Hamilton, stored ``[w x y z]``; an orientation ``q_earth_body`` is
  sensor-to-earth: it rotates sensor-frame vectors into the earth frame.
* The earth frame is ENU (x east, y north, z up) unless a filter is built with ``frame='ned'``;
  gravity is ``(0, 0, -9.81)`` so a level, still accelerometer reads about ``(0, 0, +9.81)``.
* SI units: s, rad/s, m/s², µT (magnetic field). Euler angles are roll, pitch, yaw (intrinsic ZYX).
* Arrays hold one sample per row: ``(N, 3)`` vectors, ``(N, 4)`` quaternions.

Filters: :class:`Ekf21` (the two-step EKF of Farahan et al. 2022), :class:`Paper21` (its full
21-state model as published), :class:`Madgwick`,
:class:`Mahony`, each with ``update()`` (one sample) and ``update_batch()`` (numpy arrays, read in
place, GIL released). Readers: :func:`read_csv`, :func:`read_broad`. Metrics: :func:`errors`,
:func:`rmse`, :func:`evaluate`. Simulation: :func:`simulate`. Figures: :mod:`orient.plot`.
Many recordings, serially or on a Dask cluster: :func:`run_files` (:mod:`orient.scale`).
"""

from ._orient import (  # noqa: F401  (re-exported API)
    __version__,
    Ekf21,
    Ekf21State,
    Paper21,
    Madgwick,
    Mahony,
    Error,
    UsageError,
    DataError,
    IoError,
    FLAG_INITIALISING,
    FLAG_STILL,
    FLAG_MAG_DISTURBED,
    FLAG_ACC_DISTURBED,
    FLAG_REJECTED,
    FLAG_REINITIALISED,
    FLAG_GYR_SATURATED,
    FLAG_GAP,
    FLAG_NO_MAG,
    FLAG_ACC_SKIPPED,
    FLAG_MAG_INFLATED,
    FLAG_ACC_INFLATED,
    FLAG_UPDATE_SKIPPED,
    FLAG_REST_UPDATE,
    FLAG_MAG_FIT,
    exp_quat,
    log_quat,
    exp_rot,
    log_rot,
    quat_to_matrix,
    matrix_to_quat,
    quat_to_euler,
    euler_to_quat,
    quat_multiply,
    quat_conj,
    quat_rotate,
    angle_between,
    enu_to_ned_quat,
    ned_to_enu_quat,
    enu_to_ned_vec,
    skew,
    read_csv,
    read_broad,
    merge_sensor_streams,
    errors,
    rmse,
    group_means,
    simulate,
    sim_scenario_names,
    welch_psd,
)

from .scale import run_files, summary_array  # noqa: E402,F401


#: Flag name -> bit, as in the CLI's ``flags`` column.
FLAGS = {
    "initialising": FLAG_INITIALISING,
    "still": FLAG_STILL,
    "mag_disturbed": FLAG_MAG_DISTURBED,
    "acc_disturbed": FLAG_ACC_DISTURBED,
    "rejected": FLAG_REJECTED,
    "reinitialised": FLAG_REINITIALISED,
    "gyr_saturated": FLAG_GYR_SATURATED,
    "gap": FLAG_GAP,
    "no_mag": FLAG_NO_MAG,
    "acc_skipped": FLAG_ACC_SKIPPED,
    "mag_inflated": FLAG_MAG_INFLATED,
    "acc_inflated": FLAG_ACC_INFLATED,
    "update_skipped": FLAG_UPDATE_SKIPPED,
    "rest_update": FLAG_REST_UPDATE,
    "mag_fit": FLAG_MAG_FIT,
}


def flag_names(flags):
    """Names of the bits set in one flags value (an int), e.g. ``['still']``."""
    flags = int(flags)
    return [name for name, bit in FLAGS.items() if flags & bit]


def ned_to_enu_vec(v):
    """NED vector(s) ``(..., 3)`` in ENU coordinates (the same involution as :func:`enu_to_ned_vec`)."""
    return enu_to_ned_vec(v)


def evaluate(q_est, q_ref, mask=None):
    """RMSE [deg] of ``q_est`` against ``q_ref`` (``(N, 4)`` [w x y z], sensor-to-earth) over ``mask``.

    Shorthand for ``rmse(errors(q_est, q_ref), mask)``; returns a dict with ``total_deg``,
    ``heading_deg``, ``inclination_deg`` and ``n`` (samples used: mask true and reference finite).
    """
    return rmse(errors(q_est, q_ref), mask)


__all__ = [name for name in dir() if not name.startswith("_")]
