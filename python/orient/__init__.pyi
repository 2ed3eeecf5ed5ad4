from typing import Any, Dict, List, Optional

import numpy.typing as npt

from ._orient import *  # noqa: F401,F403
from ._orient import Error as Error, UsageError as UsageError, DataError as DataError, IoError as IoError
from . import plot as plot
from .scale import run_files as run_files, summary_array as summary_array

__version__: str
FLAGS: Dict[str, int]

def flag_names(flags: int) -> List[str]: ...
def ned_to_enu_vec(v: npt.ArrayLike) -> npt.NDArray[Any]: ...
def evaluate(q_est: npt.ArrayLike, q_ref: npt.ArrayLike, mask: Optional[npt.ArrayLike] = None) -> Dict[str, float]: ...
