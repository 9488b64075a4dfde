"""The recording's scene: the timeline, the entity tree's conventions (colours,
the aircraft outline, the chase viewpoint) and the viewer's default layout
(:func:`default_blueprint`). The entity tree itself is listed in
:mod:`landsim.io.recorder`.
"""

from __future__ import annotations

import numpy as np
import rerun.blueprint as rrb

__all__ = ["TIMELINE", "AXES", "CHASE_OFFSET_W_M", "CHASE_FOV_Y_DEG", "BODY_VERTICES_A_M", "BODY_TRIANGLES", "look_at_R_WC", "default_blueprint"]



#: Where the chase viewpoint sits relative to the aircraft's CG (W frame, m:
#: behind, left, above), and its vertical field of view.
CHASE_OFFSET_W_M = np.array([-7.0, -3.0, -2.0])


CHASE_FOV_Y_DEG = 40.0


# Colours (sRGB): truth light grey, vision orange, estimate cyan, sigma dim grey.
C_TRUTH = (220, 220, 220)


C_VISION = (255, 150, 30)


C_ESTIMATE = (40, 190, 255)


C_SIGMA = (130, 130, 130)


C_AIRCRAFT = (235, 90, 60)


C_DETECTION = (60, 230, 90)


C_PROJECTED = (255, 60, 60)


C_REPROJECTED = (40, 190, 255)


# Skywalker X8 outline in the body frame A (x forward, y right, z down), metres:
# a 2.12 m flying wing with winglets. Enough to see attitude, not a CAD model.
BODY_VERTICES_A_M = np.array(
    [
        [0.40, 0.0, 0.0],  # 0 nose
        [-0.32, 1.06, 0.0],  # 1 right tip, trailing edge
        [-0.18, 0.0, 0.0],  # 2 centre trailing-edge notch
        [-0.32, -1.06, 0.0],  # 3 left tip
        [-0.14, 1.02, 0.0],  # 4 right tip, leading edge
        [-0.38, 1.06, -0.18],  # 5 right winglet top
        [-0.14, -1.02, 0.0],  # 6 left tip, leading edge
        [-0.38, -1.06, -0.18],  # 7 left winglet top
    ]
)


BODY_TRIANGLES = np.array([[0, 1, 2], [0, 2, 3], [4, 1, 5], [6, 3, 7]], dtype=np.uint32)


def look_at_R_WC(p_eye_W: np.ndarray, p_target_W: np.ndarray) -> np.ndarray:
    """R_WC of a camera (OpenCV axes: x right, y down, z forward) at ``p_eye_W``
    looking at ``p_target_W``, with the image's down direction towards W's +z."""
    z_C = p_target_W - p_eye_W
    z_C = z_C / np.linalg.norm(z_C)
    x_C = np.cross([0.0, 0.0, 1.0], z_C)
    x_C = x_C / np.linalg.norm(x_C)
    return np.column_stack([x_C, np.cross(z_C, x_C), z_C])


#: The chase viewpoint keeps a fixed offset in W, so it always looks the same way.
R_W_CHASE = look_at_R_WC(CHASE_OFFSET_W_M, np.zeros(3))


def default_blueprint() -> rrb.Blueprint:
    """The layout a recording opens with: an overview of the approach, a view
    chasing the aircraft and the camera image on top; path, attitude, speed,
    controls and camera panels and the event log below."""

    def series(origin: str, name: str) -> rrb.TimeSeriesView:
        return rrb.TimeSeriesView(origin=origin, name=name, plot_legend=rrb.PlotLegend(corner="LeftTop"))

    attitude = rrb.Tabs(
        *(series(f"series/attitude/{a}", f"{a} [deg]") for a in AXES),
        *(series(f"series/attitude_error/{a}", f"{a} error [deg]") for a in AXES),
        name="attitude",
    )
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(
                rrb.Spatial3DView(
                    origin="world",
                    name="approach",
                    eye_controls=rrb.EyeControls3D(position=[-110.0, 95.0, -40.0], look_target=[-20.0, 0.0, -3.0],
                                                   eye_up=[0.0, 0.0, -1.0]),
                ),
                rrb.Spatial3DView(origin="world", name="chase",
                                  eye_controls=rrb.EyeControls3D(tracking_entity="world/chase")),
                rrb.Spatial2DView(origin="world/camera/image", name="camera"),
            ),
            rrb.Horizontal(
                series("series/path", "height and deviations [m]"),
                attitude,
                rrb.Tabs(
                    series("series/speed", "speed [m/s]"),
                    series("series/controls", "controls"),
                    series("series/camera", "camera"),
                    series("series/vision", "vision"),
                    name="speed, controls, camera",
                ),
                rrb.TextLogView(origin="events", name="events"),
                column_shares=[3, 3, 3, 2],
            ),
            row_shares=[3, 2],
        ),
        rrb.TimePanel(timeline=TIMELINE, play_state="paused", state="collapsed"),
        collapse_panels=True,
    )


#: The timeline every temporal entity is logged on (durations, seconds).
TIMELINE = "sim"


AXES = ("roll", "pitch", "yaw")


