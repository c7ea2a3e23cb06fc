"""Synthetic scenes for the calibration tests: a numpy pinhole camera, a tagged fake arm, a red cube.

Everything is drawn with OpenCV from known geometry, so each test knows the exact answer without the twin.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import pytest

from calibration.tag_image import TAG36H11_BITS, tag36h11_image

WIDTH, HEIGHT = 640, 480
TAG_ID = 0
TAG_OFFSET_MM = (0.0, 0.0, 25.0)
TAG_BLACK_SIDE_MM = 40.0  # side of the tag's black square


@dataclass(frozen=True)
class PinholeCamera:
    """x_px ~ K [R | -R C] X, robot mm -> OpenCV pixels."""

    camera_matrix: np.ndarray
    rotation: np.ndarray  # rows: camera x (right), y (down), z (forward) in robot coordinates
    centre_mm: np.ndarray
    width: int = WIDTH
    height: int = HEIGHT

    @property
    def projection(self) -> np.ndarray:
        r = self.rotation
        return self.camera_matrix @ np.hstack([r, (-r @ self.centre_mm)[:, None]])

    def project(self, points_mm: np.ndarray) -> np.ndarray:
        pts = np.atleast_2d(np.asarray(points_mm, dtype=float))
        h = np.column_stack([pts, np.ones(len(pts))]) @ self.projection.T
        return h[:, :2] / h[:, 2:3]


def look_at(
    eye: tuple[float, float, float],
    target: tuple[float, float, float],
    up: tuple[float, float, float],
    focal_px: float = 600.0,
) -> PinholeCamera:
    eye_v, target_v = np.asarray(eye, float), np.asarray(target, float)
    forward = target_v - eye_v
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, np.asarray(up, float))
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    k = np.array([[focal_px, 0, (WIDTH - 1) / 2], [0, focal_px, (HEIGHT - 1) / 2], [0, 0, 1]])
    return PinholeCamera(k, np.vstack([right, down, forward]), eye_v)


def top_camera() -> PinholeCamera:
    """Looking straight down on the workspace from 0.65 m, image up = robot +x."""
    return look_at((220.0, 0.0, 650.0), (220.0, 0.0, 0.0), (1.0, 0.0, 0.0))


def front_camera() -> PinholeCamera:
    """In front of the arm, above the table, looking back and down at the workspace."""
    return look_at((560.0, 60.0, 380.0), (220.0, 0.0, 60.0), (0.0, 0.0, 1.0))


def background(seed: int = 0, light: float = 1.0) -> np.ndarray:
    """A grey table with blue and green patches and mild noise (nothing red on it)."""
    rng = np.random.default_rng(seed)
    img = np.full((HEIGHT, WIDTH, 3), (150, 150, 145), np.float64)
    img[40:140, 30:200] = (60, 90, 170)
    img[300:420, 420:600] = (70, 150, 80)
    img += rng.normal(0, 4, img.shape)
    return np.clip(img * light, 0, 255).astype(np.uint8)


def draw_tag(
    image: np.ndarray,
    camera: PinholeCamera,
    tag_centre_mm: np.ndarray,
    tag_id: int = TAG_ID,
    yaw_deg: float = 0.0,
) -> np.ndarray:
    """Warp a horizontal tag (facing up) centred at tag_centre_mm into the image, in place and returned."""
    ppb = 16
    tag = tag36h11_image(tag_id, pixels_per_bit=ppb, white_border_bits=1)
    n = tag.shape[0]
    bit_mm = TAG_BLACK_SIDE_MM / TAG36H11_BITS
    half = n / ppb * bit_mm / 2
    yaw = np.deg2rad(yaw_deg)
    ax = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    ay = np.array([-np.sin(yaw), np.cos(yaw), 0.0])
    centre = np.asarray(tag_centre_mm, float)
    # Tag image corners (pixel edges) -> 3-D corners; image column runs along -ay, row along -ax.
    src = np.array([[-0.5, -0.5], [n - 0.5, -0.5], [n - 0.5, n - 0.5], [-0.5, n - 0.5]], np.float64)
    world = [
        centre + (-half + (c + 0.5) / n * 2 * half) * -ay + (-half + (r + 0.5) / n * 2 * half) * -ax
        for c, r in src
    ]
    dst = camera.project(np.array(world))
    homography = cv2.getPerspectiveTransform(src.astype(np.float32), dst.astype(np.float32))
    rgb_tag = cv2.cvtColor(tag, cv2.COLOR_GRAY2RGB)
    warped = cv2.warpPerspective(
        rgb_tag, homography, (image.shape[1], image.shape[0]), flags=cv2.INTER_LINEAR
    )
    cover = (
        cv2.warpPerspective(
            np.full(tag.shape, 255, np.uint8),
            homography,
            (image.shape[1], image.shape[0]),
            flags=cv2.INTER_LINEAR,
        ).astype(np.float64)[..., None]
        / 255.0
    )
    image[:] = np.clip(image * (1 - cover) + warped * cover, 0, 255).astype(np.uint8)
    return image


def draw_cube(
    image: np.ndarray,
    camera: PinholeCamera,
    centre_mm: np.ndarray,
    size_mm: float,
    rgb: tuple[int, int, int] = (200, 25, 20),
    light: float = 1.0,
) -> np.ndarray:
    """Fill the faces of an axis-aligned cube that face the camera, shaded by a light from above."""
    c = np.asarray(centre_mm, float)
    h = size_mm / 2
    faces = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            normal = np.zeros(3)
            normal[axis] = sign
            u, v = np.eye(3)[(axis + 1) % 3], np.eye(3)[(axis + 2) % 3]
            fc = c + normal * h
            corners = np.array([fc + h * (a * u + b * v) for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))])
            if np.dot(normal, camera.centre_mm - fc) > 0:
                shade = 1.0 if axis == 2 else 0.7
                depth = np.linalg.norm(camera.centre_mm - fc)
                faces.append((depth, corners, shade))
    for _, corners, shade in sorted(faces, key=lambda f: -f[0]):
        px = camera.project(corners)
        colour = tuple(float(np.clip(ch * shade * light, 0, 255)) for ch in rgb)
        cv2.fillConvexPoly(image, np.round(px * 16).astype(np.int32), colour, lineType=cv2.LINE_AA, shift=4)
    return image


class FakeArm:
    """Reaches stretch 140..320 mm in front of the base and reports exactly the commanded point."""

    def __init__(self) -> None:
        self._position = np.array([200.0, 0.0, 100.0])
        self.moves = 0

    def is_reachable(self, xyz_mm: np.ndarray) -> bool:
        x, y, _ = xyz_mm
        return x > 0 and 140.0 <= float(np.hypot(x, y)) <= 320.0

    def move_to(self, xyz_mm: np.ndarray) -> None:
        if not self.is_reachable(xyz_mm):
            raise ValueError(f"unreachable {xyz_mm}")
        self._position = np.asarray(xyz_mm, float).copy()
        self.moves += 1

    def position_mm(self) -> np.ndarray:
        return self._position.copy()


class SceneCamera:
    """A synthetic camera that draws the fake arm's tag over a static background."""

    def __init__(self, camera: PinholeCamera, arm: FakeArm, light: float = 1.0) -> None:
        self.camera, self.arm = camera, arm
        self._background = background(light=light)

    def grab(self) -> np.ndarray:
        return draw_tag(
            self._background.copy(), self.camera, self.arm.position_mm() + np.array(TAG_OFFSET_MM)
        )


@pytest.fixture(scope="session")
def top_cam() -> PinholeCamera:
    return top_camera()


@pytest.fixture(scope="session")
def front_cam() -> PinholeCamera:
    return front_camera()
