from typing import Any, Mapping, Optional, Sequence, Tuple, Union

import numpy.typing as npt
from matplotlib.figure import Figure

Arr = npt.ArrayLike

MAX_POINTS: int

def decimate_minmax(t: Arr, y: Arr, max_points: int = ...) -> Tuple[npt.NDArray[Any], npt.NDArray[Any]]: ...
def break_wraps(t: Arr, deg: Arr, max_points: int = ...) -> Tuple[npt.NDArray[Any], npt.NDArray[Any]]: ...
def new_figure(
    width: float, height: float, nrows: int = 1, ncols: int = 1, left: float = 0.9, right: float = 0.25,
    top: float = 0.55, bottom: float = 0.5, hspace: float = 0.12, wspace: float = 0.12, **subplots_kw: Any,
) -> Tuple[Figure, npt.NDArray[Any]]: ...

def plot_orientation(
    t: Arr, result: Union[Mapping[str, Any], Arr], reference: Optional[Arr] = None, labels: Optional[str] = None,
    title: str = "Orientation", max_points: int = ...,
) -> Figure: ...
def plot_signals(
    t: Arr, raw: Arr, unbiased: Arr, label: str = "gyr", unit: str = "rad/s", title: Optional[str] = None,
    max_points: int = ...,
) -> Figure: ...
def plot_biases(
    t: Arr, result: Mapping[str, Arr], sigma: Optional[Mapping[str, Arr]] = None,
    truth: Optional[Mapping[str, Arr]] = None, gyr_deg: bool = True, title: str = "Bias estimates",
) -> Figure: ...
def plot_psd(
    freq: Arr, psd_raw: Arr, psd_filtered: Optional[Arr] = None, label: str = "signal", unit: str = "rad/s",
    title: Optional[str] = None,
) -> Figure: ...
def plot_histogram(
    data: Union[Arr, Mapping[str, Arr]], bins: Union[int, Sequence[float]] = 60, unit: str = "", label: str = "value",
    density: bool = True, title: Optional[str] = None,
) -> Figure: ...
def plot_error(
    t: Arr, errors: Mapping[str, Any], mask: Optional[Arr] = None, title: str = "Orientation error",
    max_points: int = ...,
) -> Figure: ...
