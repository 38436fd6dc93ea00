"""The self-supervised label generator (SSLG, Fig. 3 of the paper): RGB-D frame in,
label out, with every intermediate map kept.

One module per stage, plain functions over numpy arrays; this package does no
I/O and imports only :mod:`drivable.labels`, :mod:`drivable.masks` and
:mod:`drivable.geometry` from the rest of the project.

=================  ==========================================================
module             stage
=================  ==========================================================
``params``         every parameter, one frozen dataclass; the modes
``prepare``        crop, resize, disparity (Eq. 4)
``vdisparity``     III-IV: v-disparity map, steerable filter
``lines``          IV-V: Hough lines and their reading (Eq. 5, 6)
``ground``         V (default mode): ground plane, camera pose, heights
``drivable_area``  V: the drivable area M_D
``depth_anomaly``  VI: holes -> depth anomaly map D_f
``rgb_anomaly``    I-II: Algorithm 1 -> RGB anomaly map R_f
``boundaries``     VI (default mode): raised structures that bound the drivable area
``fusion``         VII: Eq. 7 and Algorithm 2
``markings``       VII (default mode): flat markings on the ground are no anomalies
``anomalies``      a record per anomaly: size, distance, height, class
``pipeline``       wires the stages: :func:`generate_label`
``mounting``       a camera mounted upside down: frames turned upright, results back
``tracking``       over time: a stream's ground, held and blended
``depth_smoothing``  over time: a stream's disparity, filtered
``matlab_compat``  MATLAB-faithful primitives for ``reference`` mode
=================  ==========================================================
"""

from ..geometry import FrameError
from .params import MODES, SSLGParams, params_for_mode
from .pipeline import SSLGResult, generate_label, generate_label_in_stream, generate_label_prepared
from .prepare import PreparedFrame, prepare_frame

__all__ = [
    "FrameError",
    "MODES",
    "SSLGParams",
    "params_for_mode",
    "SSLGResult",
    "generate_label",
    "generate_label_in_stream",
    "generate_label_prepared",
    "PreparedFrame",
    "prepare_frame",
]
