"""gesturegru from Python: motion and sound files, log-mel features, trained speech-to-gesture
models, gesture metrics and training, over the toolkit's C++ library (docs/python.md).

Arrays are NumPy arrays: motion frames float32 (frames x values, C order), BVH channels float64,
joint positions float64 (frames x 3J, root-relative). Errors: ConfigError (a bad option, named as
its config key), DataError (a bad input, naming the file and the place), RuntimeFailure; all
subclass gesturegru.Error.
"""

from ._core import (  # noqa: F401  (the public API)
    Error,
    ConfigError,
    DataError,
    RuntimeFailure,
    Bvh,
    ExpmapRepresentation,
    C3d,
    C3dEvent,
    Model,
    Stream,
    read_bvh,
    parse_bvh,
    read_c3d,
    read_audio,
    audio_info,
    write_wav,
    logmel,
    onset_times,
    speech_energy,
    logmel_options,
    onset_options,
    realism_options,
    gesture_metrics_options,
    predict_options,
    realism,
    gesture_metrics,
    metric_clips,
    frechet_distance,
    pairwise_l1_diversity,
    canonical_correlations,
    train,
)
from ._core import keys as _keys

__all__ = [name for name in dir() if not name.startswith("_")] + [
    "fgd", "diversity", "beat_consistency", "kinematics", "cca",
]


def _takes(takes):
    """A single F x 3J array or a list of them, as a list."""
    import numpy as np

    if isinstance(takes, np.ndarray):
        return [takes]
    return list(takes)


def fgd(motion, truth, clip_frames=30, **options):
    """Frechet Gesture Distance on raw-pose clips of `clip_frames` frames between `motion` and
    `truth` (each an F x 3J array of root-relative positions or a list of takes, any lengths), with
    evaluate's clips (evaluate.clip_stride_share, evaluate.max_clips). evaluate's
    sources.<name>.fgd["<clip_frames>"]."""
    a = metric_clips(_takes(truth), clip_frames, **options)
    b = metric_clips(_takes(motion), clip_frames, **options)
    if a.shape[0] < 2 or b.shape[0] < 2:
        return float("nan")
    return frechet_distance(a, b)


def diversity(motion, pairs=1000, seed=1, clip_frames=30, **options):
    """Mean L1 distance per value of random pairs of clips of `clip_frames` frames (BEAT's L1div of
    clips; evaluate's sources.<name>.diversity with evaluate.diversity_*)."""
    clips = metric_clips(_takes(motion), clip_frames, **options)
    return pairwise_l1_diversity(clips, pairs, seed)


def _own_metrics(motion, onsets=None, fps=50.0, reference=None, joint_names=None, **options):
    takes = _takes(motion)
    if onsets is not None and len(takes) == 1 and (len(onsets) == 0 or not hasattr(onsets[0], "__len__")):
        onsets = [onsets]
    return gesture_metrics(takes, {}, onsets=onsets, reference=reference, fps=fps, joint_names=joint_names,
                           **options)[_keys.sources][_keys.truth]


def beat_consistency(motion, onsets, fps=50.0, reference=None, **options):
    """Beat consistency of motion (an F x 3J array or a list of takes) with speech onsets (seconds,
    one list per take; onset_times): {onset_to_beat, beat_to_onset, beats_per_second, joints}. The
    beat threshold is relative to the mean joint speeds of `reference` takes (default: the motion
    itself), as evaluate takes the training takes."""
    return _own_metrics(motion, onsets=onsets, fps=fps, reference=reference, **options)[_keys.beat_consistency]


def kinematics(motion, fps=50.0, joint_names=None):
    """GENEA's average acceleration and jerk: {mean_acceleration, mean_jerk, joints: [{name,
    acceleration, jerk}]} of motion (an F x 3J array or a list of takes)."""
    return _own_metrics(motion, fps=fps, joint_names=joint_names)[_keys.kinematics]


def cca(x, y):
    """Canonical correlations of paired frames (N x Dx, N x Dy), descending: {first, mean, values}."""
    values = canonical_correlations(x, y)
    return {
        "first": values[0] if values else float("nan"),
        "mean": sum(values) / len(values) if values else float("nan"),
        "values": values,
    }
