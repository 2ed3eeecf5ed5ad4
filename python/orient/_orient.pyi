"""Type stubs of the compiled extension orient._orient (see orient/__init__.py for the conventions)."""

from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

ArrayF = npt.NDArray[np.float64]
ArrayLike = Union[npt.ArrayLike, Sequence[float]]
ParamValue = Union[float, bool, str, None]

__version__: str

class Error(Exception):
    exit_code: int

class UsageError(Error, ValueError): ...

class DataError(Error, ValueError):
    file: str
    line: int
    column: int
    column_name: str
    message: str

class IoError(Error, OSError):
    file: str

FLAG_INITIALISING: int
FLAG_STILL: int
FLAG_MAG_DISTURBED: int
FLAG_ACC_DISTURBED: int
FLAG_REJECTED: int
FLAG_REINITIALISED: int
FLAG_GYR_SATURATED: int
FLAG_GAP: int
FLAG_NO_MAG: int
FLAG_ACC_SKIPPED: int
FLAG_MAG_INFLATED: int
FLAG_ACC_INFLATED: int
FLAG_UPDATE_SKIPPED: int
FLAG_REST_UPDATE: int

class Ekf21State:
    """Opaque snapshot of an Ekf21 state (get_state() / set_state())."""

    @property
    def q_earth_body(self) -> ArrayF: ...
    @property
    def bias_gyr(self) -> ArrayF: ...
    @property
    def bias_acc(self) -> ArrayF: ...
    @property
    def bias_mag(self) -> ArrayF: ...
    @property
    def P(self) -> ArrayF: ...
    @property
    def samples(self) -> int: ...
    @property
    def initialised(self) -> bool: ...
    def __copy__(self) -> "Ekf21State": ...
    def __deepcopy__(self, memo: Any) -> "Ekf21State": ...

class _EkfFilter:
    """Members Ekf21 and Paper21 share (a stub-only base: not a class of the extension)."""

    rate_hz: float
    def set_initial_orientation(self, q: ArrayLike, sigma: float = 0.2) -> None: ...
    def reset(self) -> None: ...
    @staticmethod
    def param_info() -> List[Dict[str, Any]]: ...
    @property
    def params(self) -> Dict[str, Any]: ...
    @property
    def quaternion(self) -> ArrayF:
        """[w x y z] sensor-to-earth (params['frame']), w >= 0."""
    @property
    def euler_deg(self) -> ArrayF: ...
    @property
    def rate(self) -> ArrayF:
        """Unbiased angular rate [rad/s], sensor frame."""
    @property
    def lin_acc(self) -> ArrayF:
        """Linear acceleration [m/s²], sensor frame, gravity removed."""
    @property
    def field(self) -> ArrayF:
        """Compensated magnetic field [µT], sensor frame."""
    @property
    def gyr_bias(self) -> ArrayF:
        """[rad/s]"""
    @property
    def acc_bias(self) -> ArrayF:
        """[m/s²]"""
    @property
    def mag_bias(self) -> ArrayF:
        """[µT]"""
    @property
    def state21(self) -> ArrayF: ...
    @property
    def covariance21(self) -> ArrayF: ...
    @property
    def flags(self) -> int: ...
    @property
    def initialised(self) -> bool: ...

class Ekf21(_EkfFilter):
    """Two-step EKF (Farahan et al. 2022). Ekf21(rate [Hz], **params in SI units)."""

    def __init__(self, rate: float, **params: ParamValue) -> None: ...
    def update(
        self,
        gyr: Optional[ArrayLike],
        acc: Optional[ArrayLike],
        mag: Optional[ArrayLike] = None,
        dt: Optional[float] = None,
    ) -> int:
        """One sample (rad/s, m/s², µT; sensor frame); dt [s] defaults to 1/rate. acc or mag None: no
        sample of that sensor now (its correction skipped); gyr None: the others are held for the next
        call with a gyroscope reading. Returns the flags."""
    def update_batch(
        self,
        gyr: ArrayF,
        acc: ArrayF,
        mag: Optional[ArrayF] = None,
        t: Optional[ArrayF] = None,
        acc_mask: Optional[ArrayLike] = None,
        mag_mask: Optional[ArrayLike] = None,
        *,
        smooth: bool = False,
        smooth_max_records: int = 0,
    ) -> Dict[str, np.ndarray]:
        """(N,3) float64 C-contiguous inputs; acc_mask / mag_mask (N,) booleans, False = no sample of
        that sensor in the row (NaN rows are absent too); returns quat, euler_deg, rate, lin_acc,
        field, bias_gyr, bias_acc, bias_mag (float64) and flags (uint32). smooth=True: forward
        filter, then Rauch-Tung-Striebel smoothing over the whole batch; smooth_max_records=K > 0:
        checkpointed above K samples (same result, memory for K records and N/K snapshots)."""
    def get_state(self) -> Ekf21State: ...
    def set_state(self, state: Ekf21State) -> None: ...
    def set_params(self, **params: ParamValue) -> None: ...
    @property
    def euler(self) -> ArrayF:
        """roll, pitch, yaw [rad]."""
    @property
    def rotation_matrix(self) -> ArrayF: ...
    @property
    def mag_ref_earth(self) -> ArrayF:
        """Earth field m_n [µT], ENU."""
    @property
    def dip_deg(self) -> float: ...
    @property
    def covariance(self) -> ArrayF:
        """14×14 covariance of [η, x_g, x_a, x_m, m_N, m_U]."""
    @property
    def reported_covariance(self) -> ArrayF:
        """covariance with the orientation rows rescaled to the error under the measured noise."""
    @property
    def orientation_covariance(self) -> ArrayF:
        """3×3 covariance of η [rad², earth frame], from reported_covariance."""
    @property
    def nis_acc(self) -> float: ...
    @property
    def nis_mag(self) -> float: ...
    @property
    def diagnostics(self) -> dict[str, Any]:
        """Last sample's flags decoded, NIS of the last updates, running counts since reset()."""

class Paper21(_EkfFilter):
    """The paper's full 21-state EKF (docs/paper21.md); keyword arguments: Ekf21Params and p21_*."""
    def __init__(self, rate: float, **params: Any) -> None: ...
    def update(
        self, gyr: ArrayLike, acc: ArrayLike, mag: Optional[ArrayLike] = None, dt: Optional[float] = None
    ) -> int: ...
    def update_batch(
        self,
        gyr: ArrayF,
        acc: ArrayF,
        mag: Optional[ArrayF] = None,
        t: Optional[ArrayF] = None,
    ) -> Dict[str, np.ndarray]: ...

class _Baseline:
    """Members Madgwick and Mahony share (a stub-only base: not a class of the extension)."""

    rate_hz: float
    def __init__(self, rate: float, **params: float) -> None: ...
    def update(
        self, gyr: ArrayLike, acc: ArrayLike, mag: Optional[ArrayLike] = None, dt: Optional[float] = None
    ) -> None: ...
    def update_batch(
        self, gyr: ArrayF, acc: ArrayF, mag: Optional[ArrayF] = None, t: Optional[ArrayF] = None
    ) -> Dict[str, np.ndarray]:
        """Returns quat (N,4) and euler_deg (N,3); Mahony also bias_gyr (N,3) [rad/s]."""
    @property
    def quaternion(self) -> ArrayF: ...
    @property
    def euler(self) -> ArrayF: ...
    @property
    def euler_deg(self) -> ArrayF: ...
    def set_quaternion(self, q: ArrayLike) -> None: ...
    def reset(self) -> None: ...
    @property
    def params(self) -> Dict[str, float]: ...
    def set_params(self, **params: float) -> None: ...
    @staticmethod
    def param_info() -> List[Dict[str, Any]]: ...

class Madgwick(_Baseline):
    """Madgwick gradient-descent AHRS. Madgwick(rate [Hz], beta=0.1 [rad/s])."""

class Mahony(_Baseline):
    """Mahony complementary filter. Mahony(rate [Hz], kp=0.5 [rad/s], ki=0.0 [rad/s²])."""

    @property
    def gyr_bias(self) -> ArrayF: ...

def exp_quat(rv: ArrayLike) -> ArrayF: ...
def log_quat(q: ArrayLike) -> ArrayF: ...
def exp_rot(rv: ArrayLike) -> ArrayF: ...
def log_rot(R: ArrayLike) -> ArrayF: ...
def quat_to_matrix(q: ArrayLike) -> ArrayF: ...
def matrix_to_quat(R: ArrayLike) -> ArrayF: ...
def quat_to_euler(q: ArrayLike, degrees: bool = False) -> ArrayF: ...
def euler_to_quat(rpy: ArrayLike, degrees: bool = False) -> ArrayF: ...
def quat_multiply(p: ArrayLike, q: ArrayLike) -> ArrayF: ...
def quat_conj(q: ArrayLike) -> ArrayF: ...
def quat_rotate(q: ArrayLike, v: ArrayLike) -> ArrayF: ...
def angle_between(a: ArrayLike, b: ArrayLike) -> ArrayF: ...
def enu_to_ned_quat(q: ArrayLike) -> ArrayF: ...
def ned_to_enu_quat(q: ArrayLike) -> ArrayF: ...
def enu_to_ned_vec(v: ArrayLike) -> ArrayF: ...
def skew(v: ArrayLike) -> ArrayF: ...
def read_csv(
    path: str,
    *,
    columns: Union[None, str, Mapping[str, str]] = None,
    gyr_unit: str = "rad/s",
    acc_unit: str = "m/s2",
    mag_unit: str = "uT",
    time_unit: str = "s",
    rate: Optional[float] = None,
    delimiter: Optional[str] = None,
    require_mag: bool = False,
) -> Dict[str, ArrayF]: ...
def read_broad(path: str) -> Dict[str, Any]: ...
def merge_sensor_streams(
    gyr_t: ArrayF,
    gyr: ArrayF,
    acc_t: ArrayF,
    acc: ArrayF,
    mag_t: Optional[ArrayF] = None,
    mag: Optional[ArrayF] = None,
) -> Dict[str, ArrayF]:
    """Rows for Ekf21.update_batch: one per distinct time stamp, NaN where a sensor has no reading."""
def errors(q_est: ArrayLike, q_ref: ArrayLike) -> Dict[str, ArrayF]: ...
def rmse(errors: Mapping[str, ArrayLike], mask: Optional[ArrayLike] = None) -> Dict[str, float]: ...
def group_means(trials_json: str, per_trial: Mapping[str, Mapping[str, float]]) -> Dict[str, Dict[str, float]]: ...
def simulate(scenario: str = "brisk", **config: Any) -> Dict[str, Any]: ...
def sim_scenario_names() -> List[str]: ...
def welch_psd(
    x: ArrayLike, fs: float, *, segment_length: int = 1024, overlap: float = 0.5, window: str = "hann",
    detrend: bool = True
) -> Tuple[ArrayF, ArrayF]: ...
