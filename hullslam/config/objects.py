"""Config of the object detector in sonar frames (``hullslam.frontend.objects``).

Sizes are on the hull plate (m) or in the polar image (range m, bearing deg), so the same
config works at any image size. Ratios are of a local mean intensity to the background.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from hullslam.config.base import StrictModel
from hullslam.config.registration import DefaultPreset, PresetSection


class PositionSigma(StrictModel):
    """1-sigma error of a detection's position in slant range (m) and bearing (deg)."""

    range_m: float = Field(gt=0, le=10)
    bearing_deg: float = Field(gt=0, le=90)


class ObjectDetectorConfig(StrictModel):
    """Dark regions (openings, acoustic shadows) and bright ridges, tested and classified.

    Thresholds fitted on ``configs/scenarios/objects_train.yaml`` (seeds 1, 2) only;
    experiments/object_detection reports them on other scenes.
    """

    # --- the background and the local mean ------------------------------------------------
    # Block means of this size make the background's coarse grid; a rank filter over
    # ``max_object_m`` of range and ``max_object_deg`` of bearing keeps dark objects up to
    # that size out of it, so a thruster tunnel does not darken its own background.
    block_range_m: float = Field(0.3, gt=0, le=5)
    block_bearing_deg: float = Field(4.0, gt=0, le=45)
    max_object_m: float = Field(2.4, gt=0, le=20)
    max_object_deg: float = Field(36.0, gt=0, le=180)
    # Blocks under this share of the frame's lit level (the 90th percentile of the blocks) are
    # not searched unless lit plate encloses them (near range before the beam meets the
    # hull, the bilge curving away, air beyond the waterline).
    min_background: float = Field(0.2, gt=0, lt=1)
    # Local mean over this window (object scale): speckle averaged, small openings kept.
    window_range_m: float = Field(0.1, gt=0, le=2)
    window_bearing_deg: float = Field(1.5, gt=0, le=20)

    # --- dark regions ------------------------------------------------------------------------
    # Hysteresis: a dark region holds a bin under ``dark_ratio`` and grows over the bins
    # under ``grow_ratio`` connected to it.
    dark_ratio: float = Field(0.35, gt=0, lt=1)
    grow_ratio: float = Field(0.55, gt=0, lt=1)
    min_area_m2: float = Field(0.02, gt=0, le=10)  # smaller dark regions are speckle
    max_extent_m: float = Field(3.5, gt=0, le=50)  # longer ones are hull shape, not objects
    # Shadow test: the band of range before a dark region's core searched for the
    # protrusion's bright return (an anode's face), and how bright: the cross-beam mean ratio
    # relative to the plate beside the band.
    lead_m: float = Field(0.6, gt=0, le=5)
    lead_ratio: float = Field(1.5, gt=1, le=50)
    face_m: float = Field(0.04, gt=0, le=1)  # depth of a face's return along the beam
    # Openings and shadows return nothing: their core (the darker half of the region) is
    # under ``hole_ratio`` (``hole_ratio_large`` for a region of a grating's size); a
    # grating's bars return, so its core is above it.
    hole_ratio: float = Field(0.35, gt=0, lt=1)
    hole_ratio_large: float = Field(0.25, gt=0, lt=1)

    # --- bilge keel --------------------------------------------------------------------------
    # Per beam, a ridge brighter than ``keel_ratio`` x the plate at its range (ROW_PERCENTILE
    # of its block row) with darkness (under ``keel_dark_ratio`` x the lit level) in the
    # ``keel_ridge_m`` before it and from it to the end of the range (at least
    # ``keel_min_shadow_m``), over ``keel_min_deg`` of adjacent beams: a fin higher than the
    # sonar on a hull curving away.
    keel_ratio: float = Field(0.6, gt=0, le=50)
    keel_dark_ratio: float = Field(0.15, gt=0, lt=1)
    keel_ridge_m: float = Field(0.3, gt=0, le=5)
    keel_min_deg: float = Field(5.0, gt=0, le=180)
    keel_min_shadow_m: float = Field(1.0, gt=0, le=50)
    line_sigma_along_m: float = Field(10.0, gt=0, le=1000)  # a line's position along it

    # --- classification ---------------------------------------------------------------------
    # A grating: its core (darker half) and its mean under these ratios, and this large.
    grating_ratio: float = Field(0.4, gt=0, lt=1)
    grating_mean_ratio: float = Field(0.5, gt=0, lt=1)
    grating_min_area_m2: float = Field(0.45, gt=0, le=50)

    # --- scores ------------------------------------------------------------------------------
    # A dark region is reported when its score, (1 - mean ratio) x sqrt(bins / 2) (a
    # CFAR-like statistic of the speckle), reaches this; experiments/object_detection sweeps
    # it for the PR curves.
    min_score: float = Field(3.0, ge=0, le=1e4)
    # The keel's score is its ridge's contrast to the lit level x sqrt(beams).
    keel_min_score: float = Field(6.0, ge=0, le=1e4)
    keel_min_length_m: float = Field(0.5, ge=0, le=100)  # of the ridge seen, on the plate
    # Dark regions farther than this (slant range) are not reported: the far fade leaves the
    # speckle's dark patches as dark as small objects there.
    max_range_m: float = Field(7.0, gt=0, le=100)

    # --- position covariance -----------------------------------------------------------------
    # Per type, propagated through the plate projection (geometry.sonar.plate_jacobian).
    sigma_anode: PositionSigma = PositionSigma(range_m=0.159, bearing_deg=0.54)
    sigma_hole: PositionSigma = PositionSigma(range_m=0.039, bearing_deg=0.48)
    sigma_sea_chest_grating: PositionSigma = PositionSigma(range_m=0.031,
                                                          bearing_deg=0.4)
    # The keel is a line: across it this, along it ``line_sigma_along_m`` (uninformative).
    keel_sigma_across_m: float = Field(0.091, gt=0, le=10)

    def position_sigma(self, kind: str) -> PositionSigma:
        """The position sigmas of a detection of type ``kind`` (not the keel)."""
        return getattr(self, f"sigma_{kind}")


class ObjectAssociationConfig(StrictModel):
    """Detections to map objects (the a-priori map and the objects mapped so far).

    Gate: the squared Mahalanobis distance of a detection to a map object's predicted body
    position, under the detection's covariance, the back-end's marginal covariance of the
    pose (relative to the keyframe that mapped the object) and the map object's own, below the
    chi-square quantile ``gate_probability`` (2 dof). Joint test: the pairwise consistency
    of two associations (the vector between the detections against the one between the
    objects) at ``pairwise_probability``; the largest consistent set is taken, and a
    detection that another equally large set assigns elsewhere is left out (aliasing).
    """

    gate_probability: float = Field(0.99, gt=0, lt=1)
    pairwise_probability: float = Field(0.99, gt=0, lt=1)
    # 1-sigma position error of the a-priori map (objects.yaml, a general-arrangement
    # drawing), m, on the hull plate.
    map_sigma_m: float = Field(0.05, gt=0, le=10)
    # Floor of the relative pose uncertainty (the difference of two marginals can vanish
    # after a loop closure): rotation deg, translation m, 1 sigma.
    floor_sigma_deg: float = Field(0.5, gt=0, le=45)
    floor_sigma_m: float = Field(0.03, gt=0, le=10)
    # A detection none of the map objects gates becomes a new map object (an id
    # "obj_NNNNN") after ``confirm_sightings`` sightings, when it scores ``map_min_score``.
    map_min_score: float = Field(4.0, ge=0, le=1e4)
    confirm_sightings: int = Field(2, ge=1, le=100)
    # A tentative object not seen again within this time is dropped (clutter), s.
    tentative_timeout_s: float = Field(5.0, gt=0, le=3600)
    # Candidate search: objects within this of the detection's world point plus its gate
    # radius are looked up in the spatial index (the map moves between index rebuilds), m.
    index_slack_m: float = Field(1.0, ge=0, le=100)


class LoopClosureConfig(StrictModel):
    """Image-to-map loop closures: a map object seen again after ``min_gap_s`` (a revisit)
    gives a candidate pair (the keyframe that mapped it, this keyframe), verified by
    registering the reference frame against this one resampled to the reference's view under
    the matched objects' relative pose (``frontend.objects.stage``), and kept when the
    registration is sure (``min_psr``), agrees with the estimate's relative pose
    (Mahalanobis at ``consistency_probability``, 3 dof) and carries the matched objects onto
    their detections (``object_probability``, 2 dof each)."""

    min_gap_s: float = Field(60.0, gt=0, le=1e6)
    # The registration of the resampled view (PSR at width_px 512): fitted on
    # objects_aliasing seed 11 and objects_revisit seed 22 (experiments/loop_closure: the
    # smallest whole PSR above every wrong candidate passing the pose check, 14.1); true
    # revisits give 28-31 on tests/test_loop_closure.py's scene, a look-alike place 12.
    min_psr: float = Field(15.0, ge=0, le=1e4)
    consistency_probability: float = Field(0.999, gt=0, lt=1)
    object_probability: float = Field(0.99, gt=0, lt=1)
    # At most this many reference keyframes registered per keyframe, and after an accepted
    # closure none for ``hold_s`` (the revisit goes on; one closure per pass is enough). A
    # reference rejected is not verified again for ``retry_s`` (the next keyframes of the
    # pass see it nearly as this one did).
    max_registrations: int = Field(2, ge=1, le=20)
    hold_s: float = Field(5.0, ge=0, le=3600)
    retry_s: float = Field(2.0, ge=0, le=3600)
    # The registration of the two frames: a preset's short name or its section, as
    # ``frontend.sonar_odometry.registration`` takes it; the Cartesian fan's width, px.
    registration: PresetSection = DefaultPreset()
    width_px: int = Field(512, ge=128, le=4096)
    # Rotations about the matched objects' centre tried before the last registration (the
    # objects' positions leave the rotation less sure than the translation): the steps of
    # search_step_deg within 3 sigma of the guess's rotation either way (the objects' rigid
    # fit; one object: the estimate's), rounded, at most search_deg. (Ranking the tries on a coarser
    # fan, 256 or 384 px, picked the wrong rotation: benchmarks/objects/README.md.)
    search_deg: float = Field(4.0, ge=0, le=45)
    search_step_deg: float = Field(2.0, gt=0, le=45)
    # Relative-pose covariance of an accepted closure: the registration's, scaled by this
    # (its peak covariance is calibrated for consecutive frames, not for a revisit), plus a
    # floor (1 sigma, x and y m, yaw deg) for what the rotation search leaves.
    covariance_scale: float = Field(4.0, gt=0, le=1e6)
    floor_sigma_m: float = Field(0.05, gt=0, le=10)
    floor_sigma_deg: float = Field(0.5, gt=0, le=45)


class ObjectsConfig(StrictModel):
    """The ``objects`` and ``loop_closure`` sources (``frontend.objects``): the detector in
    the keyframes' sonar frames, the association to the map, the loop-closure verification,
    and (robustness studies only) ``wrong_candidate_share``: for that share of the
    detections a wrong map object of the same type (drawn with ``seed``) joins the gated
    candidates before the joint test, as a detector confusing two objects would."""

    enabled: bool = True
    detector: ObjectDetectorConfig = ObjectDetectorConfig()
    association: ObjectAssociationConfig = ObjectAssociationConfig()
    loop_closure: LoopClosureConfig = LoopClosureConfig()
    wrong_candidate_share: float = Field(0.0, ge=0, le=1)
    seed: int = Field(0, ge=0)
    # Which detections become landmark observations: ``associated`` (the accepted, jointly
    # consistent associations with confirmed map objects) or ``all`` (those, and every other
    # point detection under an id of its own, for a back-end that associates sightings
    # itself: the particle filter with data_association maximum_likelihood, which keeps
    # the hypotheses a single gated estimate cannot: relocalisation on the a-priori map).
    sightings: Literal["associated", "all"] = "associated"
    # Truth labels (loop_candidates.csv ``truth_same``, with the recording's ground truth):
    # a detection is on an a-priori object when its true chart point lies this close to the
    # object's rectangle, and two sightings are of the same thing when their true plate
    # points lie this close, m.
    truth_radius_m: float = Field(0.5, gt=0, le=10)
