from typing import Any, Mapping, Optional, Sequence, Union

import numpy.typing as npt
from matplotlib.figure import Figure

Arr = npt.ArrayLike

def plot_orientation(
    t: Arr, result: Union[Mapping[str, Any], Arr], reference: Optional[Arr] = None, labels: Optional[str] = None,
    title: str = "Orientation",
) -> Figure: ...
def plot_signals(
    t: Arr, raw: Arr, unbiased: Arr, label: str = "gyr", unit: str = "rad/s", title: Optional[str] = None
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
    t: Arr, errors: Mapping[str, Any], mask: Optional[Arr] = None, title: str = "Orientation error"
) -> Figure: ...
