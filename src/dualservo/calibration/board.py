"""Finding the calibration board's inner corners, numbered as the board model numbers them."""

from __future__ import annotations

import cv2
import numpy as np

from dualservo.objects import CalibrationBoard


def detect_board(rgb: np.ndarray, board: CalibrationBoard) -> np.ndarray | None:
    """(N, 2) sub-pixel corners in the order of ``board.corners_B``, or None if not fully seen.

    OpenCV numbers the corners in one of four ways. The board is seen from its
    printed side, so x then y of the board turn counter-clockwise in the image:
    that fixes a mirrored numbering. The dark square at the board's -x, -y
    corner then fixes a half turn.
    """
    gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    nx, ny = board.pattern
    found, corners = cv2.findChessboardCorners(gray, (nx, ny), flags=cv2.CALIB_CB_ADAPTIVE_THRESH
                                               | cv2.CALIB_CB_NORMALIZE_IMAGE)
    if not found:
        return None
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.01)
    corners = cv2.cornerSubPix(gray, corners, (5, 5), (-1, -1), criteria)
    grid = corners.reshape(ny, nx, 2)
    along, across = grid[0, 1] - grid[0, 0], grid[1, 0] - grid[0, 0]
    if along[0] * across[1] - along[1] * across[0] > 0:  # clockwise in the image: mirrored numbering
        grid = grid[:, ::-1]
        along, across = grid[0, 1] - grid[0, 0], grid[1, 0] - grid[0, 0]
    u, v = np.rint(grid[0, 0] - (along + across) / 2).astype(int)
    if not (0 <= v < gray.shape[0] and 0 <= u < gray.shape[1]):
        return None
    dark_threshold = (float(gray[grid[..., 1].astype(int), grid[..., 0].astype(int)].mean()))
    if gray[v, u] > dark_threshold:  # the corner square next to corner 0 is light: half a turn off
        grid = grid[::-1, ::-1]
    return grid.reshape(-1, 2).astype(float)
