"""Labels without a labeller: a teacher's confident pixels on a site's own frames, and the guard that
decides whether a model trained on them may replace its parent.

The teacher is one model or several (their ground probabilities averaged), each also run on the
mirrored frame and mirrored back; a pixel is labelled where the averaged probability is at least
``threshold`` sure either way and left void (255) elsewhere, so the student learns only what the
teacher is sure of. TensorFlow-free: teachers are any predictors (.tflite on LiteRT runs here).
"""

from dataclasses import dataclass

import cv2
import numpy as np

from navseg_keras.lite.core.errors import UserError
from navseg_keras.lite.core.labels import VOID
from navseg_keras.lite.core.outputs import check_output_dir, write_text_atomic
from navseg_keras.lite.labelling.selection import candidate_frames
from navseg_keras.lite.masks.confidence import boundary_confidence

DEFAULT_THRESHOLD = 0.8  # the measured recipe: 91.7% of the corridor pixels kept at 0.8
DEFAULT_FRAMES = 300


class PseudoLabelError(UserError):
    """A site source, teacher or setting that label-free adaptation cannot use."""


def teacher_probability(teachers, frame_rgb, flips=True):
    """The ground probability of ``teachers`` averaged (with each one's mirrored frame, if ``flips``)."""
    total, count = None, 0
    for teacher in teachers:
        views = [(frame_rgb, False)] + ([(np.ascontiguousarray(frame_rgb[:, ::-1]), True)] if flips else [])
        for image, mirrored in views:
            p = teacher.predict(image).ground_probability
            p = p[:, ::-1] if mirrored else p
            total = p.astype(np.float32) if total is None else total + p
            count += 1
    return total / count


def pseudo_label(probability, threshold=DEFAULT_THRESHOLD):
    """0 / 1 where the probability is at least ``threshold`` sure, VOID elsewhere."""
    labels = np.full(probability.shape, VOID, np.uint8)
    labels[probability >= threshold] = 1
    labels[probability <= 1 - threshold] = 0
    return labels


@dataclass
class PseudoLabelled:
    frames: int
    kept_share: float  # pixels labelled (not void), over all frames
    ground_share: float  # of the labelled pixels


def write_pseudo_labels(source, teachers, out, count=DEFAULT_FRAMES, threshold=DEFAULT_THRESHOLD, flips=True,
                        on_progress=None):
    """Writes ``count`` frames of ``source`` (evenly spaced) with the teachers' pseudo-labels as a
    folder dataset ``out/train/{images,masks}`` plus ``out/labels.json``; returns what it kept."""
    if not 0.5 < threshold < 1:
        raise PseudoLabelError(f"--threshold {threshold}: give a confidence in (0.5, 1), e.g. {DEFAULT_THRESHOLD}")
    if count < 1:
        raise PseudoLabelError(f"--frames {count}: give at least 1")
    candidates = candidate_frames(source, count)
    out = check_output_dir(out, "--out")
    images, masks = check_output_dir(out / "train" / "images", "--out"), check_output_dir(out / "train" / "masks", "--out")
    kept = ground = pixels = 0
    for index, candidate in enumerate(candidates):
        rgb = cv2.cvtColor(candidate.image, cv2.COLOR_BGR2RGB)
        labels = pseudo_label(teacher_probability(teachers, rgb, flips), threshold)
        for path, array in ((images / f"{candidate.name}.png", candidate.image), (masks / f"{candidate.name}.png", labels)):
            if not cv2.imwrite(str(path), array):
                raise PseudoLabelError(f"--out {out}: cannot write {path}")
        labelled = labels != VOID
        kept, ground, pixels = kept + labelled.sum(), ground + (labels == 1).sum(), pixels + labels.size
        if on_progress is not None:
            on_progress(index + 1, len(candidates))
    write_text_atomic(out / "labels.json", '{"ground_ids": [1], "void_ids": [255]}')
    return PseudoLabelled(len(candidates), float(kept / pixels), float(ground / max(1, kept)))


# The guard's limits: a student that moved this far from its parent on the site's own frames is refused
MAX_GROUND_SHIFT = 0.15  # the ground's share of the frame, absolute
MIN_AGREEMENT = 0.80  # pixels where student and parent agree
MAX_CONFIDENCE_DROP = 0.05  # the frames' mean boundary confidence


def guard(parent, student, frames_rgb):
    """``(verdict, facts)``: verdict None when ``student`` stays sane beside ``parent`` on the site's
    frames (ground share, agreement, confidence), else one line saying why it is refused."""
    shares, agreements, confidences = [], [], []
    for frame in frames_rgb:
        before, after = parent.predict(frame, output_size="model"), student.predict(frame, output_size="model")
        shares.append((float(before.mask.mean()), float(after.mask.mean())))
        agreements.append(float(np.mean(before.mask == after.mask)))
        confidences.append((boundary_confidence(before.ground_probability),
                            boundary_confidence(after.ground_probability)))
    share_before, share_after = np.mean(shares, axis=0)
    confidence_before, confidence_after = np.mean(confidences, axis=0)
    agreement = float(np.mean(agreements))
    facts = {"ground_share": [round(float(share_before), 4), round(float(share_after), 4)],
             "agreement_with_parent": round(agreement, 4),
             "confidence": [round(float(confidence_before), 4), round(float(confidence_after), 4)]}
    if abs(share_after - share_before) > MAX_GROUND_SHIFT:
        return (f"the ground's share of the site's frames moved from {share_before:.3f} to {share_after:.3f} "
                f"(more than {MAX_GROUND_SHIFT})"), facts
    if agreement < MIN_AGREEMENT:
        return f"it agrees with its parent on only {agreement:.3f} of the pixels (at least {MIN_AGREEMENT})", facts
    if confidence_after < confidence_before - MAX_CONFIDENCE_DROP:
        return (f"its confidence fell from {confidence_before:.3f} to {confidence_after:.3f} "
                f"(by more than {MAX_CONFIDENCE_DROP})"), facts
    return None, facts
