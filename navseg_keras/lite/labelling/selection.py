"""Which frames of a site to label: spread over time and appearance, weighted to where the model is unsure.

Candidates are up to ``MAX_CANDIDATES`` frames evenly spaced over a video or an image folder.
Each is run through the current model once; its embedding is a small thumbnail of the frame in
Lab colour and of the model's ground probability (what the scene looks like and what the model
makes of it), plus its position in time; its uncertainty is the mean binary entropy of the
ground probability. Strategies:

- ``random``: a seeded draw, the baseline;
- ``even`` (the default): the frame nearest the middle of each of K equal stretches of the
  timeline. Measured best on a building the model never saw (docs/reports/adaptation.md): the
  spread over the walk is what beats random frames, and the model's choice within a stretch
  did not add to it;
- ``diverse``: k-center greedy on the embeddings (each pick the candidate farthest from those
  picked), which covers the site's looks and its timeline;
- ``diverse_uncertain``: k-center greedy with each distance weighted by the
  candidate's uncertainty, so of two equally new frames the one the model is less sure of wins;
- ``spread_uncertain``: ``diverse_uncertain`` held to one frame from each of K
  equal stretches of the timeline. Unheld, the look of a site changes most in one stretch and
  k-center takes most of its frames there; held, the frames cover the whole walk as a random
  draw does, and within each stretch the newest-looking, least sure frame wins.
"""

from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from navseg_keras.lite.core.datasets import IMAGE_SUFFIXES, read_bgr
from navseg_keras.lite.core.errors import UserError
from navseg_keras.lite.core.progress import progress

STRATEGIES = ("random", "even", "diverse", "diverse_uncertain", "spread_uncertain")
DEFAULT_STRATEGY = "even"
MAX_CANDIDATES = 400
THUMBNAIL = (8, 16)  # rows, columns of the embedding's thumbnails
TIME_WEIGHT = 0.5  # the timeline's share of an embedding, against the thumbnails' spread


class SelectionError(UserError):
    """A source or setting that selection cannot use; the message names it."""


@dataclass
class Candidate:
    name: str  # the frame's name in the outputs: frame_NNNNNN for a video, the file's stem for a folder
    position: float  # 0 .. 1 through the source
    image: np.ndarray  # BGR uint8, the source's size
    probability: np.ndarray = field(default=None, repr=False)  # ground probability at the frame's size
    uncertainty: float = 0.0
    embedding: np.ndarray = field(default=None, repr=False)


def candidate_frames(source, limit=MAX_CANDIDATES):
    """Up to ``limit`` :class:`Candidate` frames evenly spaced over a video file or an image folder."""
    if limit < 1:
        raise SelectionError(f"candidates {limit}: give at least 1")
    path = Path(source)
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not files:
            raise SelectionError(f"--source {source}: no {'/'.join(IMAGE_SUFFIXES)} images found")
        chosen = np.unique(np.linspace(0, len(files) - 1, min(limit, len(files))).round().astype(int))
        candidates = []
        for index in chosen:
            image = read_bgr(files[index])
            if image is None:
                raise SelectionError(f"--source {source}: {files[index].name} cannot be read as an image")
            candidates.append(Candidate(files[index].stem, index / max(1, len(files) - 1), image))
        return candidates
    if not path.is_file():
        raise SelectionError(f"--source {source}: no such video file or image folder")
    capture = cv2.VideoCapture(str(path))
    if not capture.isOpened():
        raise SelectionError(f"--source {source}: OpenCV cannot open it as a video")
    total = int(capture.get(cv2.CAP_PROP_FRAME_COUNT))
    if total > 0:
        wanted = set(np.linspace(0, total - 1, min(limit, total)).round().astype(int).tolist())
    else:  # a frame count the container does not state: the first frames
        wanted = set(range(limit))
    last_wanted = max(wanted)
    candidates, index = [], 0
    try:
        while index <= last_wanted:
            if index in wanted:
                ok, image = capture.read()
                if not ok:
                    break
                candidates.append(Candidate(f"frame_{index:06d}", index, image))
            elif not capture.grab():
                break
            index += 1
    finally:
        capture.release()
    if not candidates:
        raise SelectionError(f"--source {source}: no frame could be decoded")
    last = max(1, candidates[-1].position)
    for candidate in candidates:
        candidate.position = candidate.position / last
    return candidates


def score(candidates, predictor):
    """Runs the model on each candidate: its ground probability, uncertainty and embedding."""
    for candidate in progress(candidates, "scoring the candidate frames"):
        rgb = cv2.cvtColor(candidate.image, cv2.COLOR_BGR2RGB)
        candidate.probability = predictor.predict(rgb).ground_probability
        p = np.clip(candidate.probability, 1e-6, 1 - 1e-6)
        candidate.uncertainty = float(np.mean(-(p * np.log2(p) + (1 - p) * np.log2(1 - p))))
        size = THUMBNAIL[::-1]
        lab = cv2.cvtColor(cv2.resize(candidate.image, size, interpolation=cv2.INTER_AREA), cv2.COLOR_BGR2LAB)
        ground = cv2.resize(candidate.probability.astype(np.float32), size, interpolation=cv2.INTER_AREA)
        candidate.embedding = np.concatenate([lab.reshape(-1).astype(np.float32) / 255.0, ground.reshape(-1)])
    return candidates


def k_center(embeddings, count, weights=None, groups=None):
    """Indices of ``count`` rows picked greedily, each the farthest (times its weight) from those
    already picked; the first is the one farthest from the mean (times its weight). With
    ``groups`` (a label per row), a group that has given a row gives no other."""
    embeddings = np.asarray(embeddings, np.float64)
    weights = np.ones(len(embeddings)) if weights is None else np.asarray(weights, np.float64)
    if groups is None:
        groups = np.arange(len(embeddings))
    elif count > len(np.unique(groups)):
        raise ValueError(f"{count} picks from {len(np.unique(groups))} groups: give at most one per group")
    groups = np.asarray(groups)
    distance = np.linalg.norm(embeddings - embeddings.mean(0), axis=1)
    picked = []
    for _ in range(min(count, len(embeddings))):
        gain = distance * weights
        gain[np.isin(groups, groups[picked])] = -np.inf
        choice = int(np.argmax(gain))
        picked.append(choice)
        distance = np.minimum(distance, np.linalg.norm(embeddings - embeddings[choice], axis=1))
    return picked


def select(candidates, count, strategy=DEFAULT_STRATEGY, seed=0):
    """The chosen candidates (scored by :func:`score`), in the order they were picked."""
    if strategy not in STRATEGIES:
        raise SelectionError(f"--strategy {strategy}: use one of {', '.join(STRATEGIES)}")
    if count < 1:
        raise SelectionError(f"--count {count}: give at least 1 frame to label")
    if count > len(candidates):
        raise SelectionError(f"--count {count}: the source gives only {len(candidates)} candidate frames")
    if strategy == "random":
        return [candidates[i] for i in np.random.default_rng(seed).choice(len(candidates), count, replace=False)]
    if strategy == "even":
        positions = np.array([c.position for c in candidates])
        middles = (np.arange(count) + 0.5) / count * (positions.max() - positions.min()) + positions.min()
        return [candidates[int(np.argmin(np.abs(positions - m)))] for m in middles]
    looks = np.stack([c.embedding for c in candidates])
    spread = float(np.linalg.norm(looks - looks.mean(0), axis=1).mean()) or 1.0
    timeline = np.array([[c.position * spread * TIME_WEIGHT] for c in candidates])
    weights = groups = None
    if strategy in ("diverse_uncertain", "spread_uncertain"):
        uncertainty = np.array([c.uncertainty for c in candidates])
        ranks = uncertainty.argsort().argsort() / max(1, len(candidates) - 1)
        weights = 0.5 + ranks  # the surest frame counts half, the least sure one and a half
    if strategy == "spread_uncertain":
        # candidates are in time order: K stretches of (nearly) equal counts, each non-empty
        groups = np.arange(len(candidates)) * count // len(candidates)
    return [candidates[i] for i in k_center(np.hstack([looks, timeline]), count, weights, groups)]
