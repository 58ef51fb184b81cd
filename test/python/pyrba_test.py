"""Tests of the pyrba module on a small synthetic BAL problem (and a recorded sequence).

Run by ctest (pyrba_test): python3 pyrba_test.py MODULE_DIR DATA_DIR. The recorded-data test
skips when the data is missing, and fails then under RBA_REQUIRE_DATA=1.
"""
import math
import os
import sys
import tempfile
import unittest

import numpy as np

MODULE_DIR, DATA_DIR = sys.argv[1], os.environ.get("RBA_DATA_DIR") or sys.argv[2]
sys.path.insert(0, MODULE_DIR)
import pyrba  # noqa: E402


def rotation(angle_axis):
    """Rodrigues' formula."""
    theta = np.linalg.norm(angle_axis)
    if theta < 1e-12:
        return np.eye(3)
    k = angle_axis / theta
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(theta) * K + (1 - math.cos(theta)) * K @ K


def synthetic_problem(seed=3):
    """Six BAL cameras (looking down -z) over 80 points; noisy pixels, perturbed start."""
    rng = np.random.default_rng(seed)
    cameras = np.zeros((6, 9))
    for k in range(6):
        cameras[k, 0:3] = [0.02 * k, -0.03 * k, 0.01]
        centre = np.array([0.4 * k - 1.0, 0.1 * k, 6.0])
        cameras[k, 3:6] = -rotation(cameras[k, 0:3]) @ centre
        cameras[k, 6:9] = [500.0, 0.0, 0.0]
    points = rng.uniform([-2, -1.5, -1], [2, 1.5, 1], size=(80, 3))
    observations = []
    for k in range(6):
        for i in range(80):
            p = rotation(cameras[k, 0:3]) @ points[i] + cameras[k, 3:6]
            pixel = -500.0 * p[0:2] / p[2] + rng.normal(0, 0.5, 2)
            observations.append([k, i, pixel[0], pixel[1]])
    start_cameras = cameras.copy()
    start_cameras[1:, 0:3] += rng.normal(0, 0.01, (5, 3))
    start_cameras[1:, 3:6] += rng.normal(0, 0.05, (5, 3))
    start_points = points + rng.normal(0, 0.05, points.shape)
    return start_cameras, start_points, np.array(observations)


def write_bal(path, cameras, points, observations):
    with open(path, "w") as f:
        f.write(f"{len(cameras)} {len(points)} {len(observations)}\n")
        for c, i, x, y in observations:
            f.write(f"{int(c)} {int(i)} {x!r} {y!r}\n")
        for value in np.concatenate([cameras.ravel(), points.ravel()]):
            f.write(f"{value!r}\n")


class SolveTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.problem = synthetic_problem()
        cls.relative = pyrba.solve(*cls.problem, frame="relative", max_iterations=50)
        cls.glob = pyrba.solve(*cls.problem, frame="global", max_iterations=50)

    def test_cost_decreases_to_the_noise(self):
        for result in (self.relative, self.glob):
            s = result["summary"]
            self.assertLess(s["final_cost"], 0.05 * s["initial_cost"], s["brief_report"])
            # Pixel noise 0.5 px per coordinate: about 0.7 px per measurement, less the fit.
            self.assertLess(s["rms_reprojection_px"], 0.75, s["brief_report"])
            self.assertEqual(s["num_residuals"], len(self.problem[2]))  # One per observation.

    def test_frames_agree(self):
        r, g = self.relative["summary"], self.glob["summary"]
        self.assertEqual(r["frame"], "relative")
        self.assertEqual(g["frame"], "global")
        self.assertAlmostEqual(r["initial_cost"] / g["initial_cost"], 1.0, delta=1e-9)
        self.assertAlmostEqual(r["final_cost"] / g["final_cost"], 1.0, delta=1e-6)
        np.testing.assert_allclose(self.relative["points"], self.glob["points"], atol=1e-5)

    def test_results_in_the_bal_world(self):
        cameras, points, _ = self.problem
        for result in (self.relative, self.glob):
            self.assertEqual(result["poses"].shape, (6, 4, 4))
            self.assertEqual(result["cameras"].shape, (6, 9))
            self.assertEqual(result["points"].shape, (80, 3))
            # The gauge: camera 0 (the root) keeps its pose; only its intrinsics move.
            np.testing.assert_allclose(result["cameras"][0, 0:6], cameras[0, 0:6], atol=1e-9)
            # poses[k] is camera to world, the inverse of the BAL row's world to camera.
            for k in range(6):
                T = result["poses"][k]
                R = rotation(result["cameras"][k, 0:3])
                np.testing.assert_allclose(T[0:3, 0:3], R.T, atol=1e-9)
                np.testing.assert_allclose(T[0:3, 3], -R.T @ result["cameras"][k, 3:6], atol=1e-9)

    def test_file_and_arrays_agree(self):
        with tempfile.TemporaryDirectory() as folder:
            path = os.path.join(folder, "problem.txt")
            write_bal(path, *self.problem)
            from_file = pyrba.solve_bal(path, frame="relative", max_iterations=50)
        self.assertEqual(from_file["summary"]["final_cost"], self.relative["summary"]["final_cost"])
        np.testing.assert_array_equal(from_file["points"], self.relative["points"])

    def test_max_iterations_is_used(self):
        result = pyrba.solve(*self.problem, frame="global", max_iterations=1)
        self.assertLessEqual(result["summary"]["iterations"], 2)

    def test_bad_path_names_the_file(self):
        path = "/nonexistent/folder/problem-1-2-3.txt"
        with self.assertRaisesRegex(ValueError, "problem-1-2-3.txt"):
            pyrba.solve_bal(path)

    def test_bad_arrays_and_options(self):
        cameras, points, observations = self.problem
        bad = observations.copy()
        bad[7, 0] = 6
        with self.assertRaisesRegex(ValueError, "observations row 7: camera index 6 out of range"):
            pyrba.solve(cameras, points, bad)
        with self.assertRaisesRegex(ValueError, r"points must have shape \(n, 3\), got \(80, 2\)"):
            pyrba.solve(cameras, points[:, 0:2], observations)
        with self.assertRaisesRegex(ValueError, "frame must be 'relative' or 'global', got 'world'"):
            pyrba.solve(cameras, points, observations, frame="world")


class ReconstructTest(unittest.TestCase):
    def test_kitti_trajectory(self):
        path = os.path.join(DATA_DIR, "kitti", "odometry_06_first51")
        if not os.path.isdir(path):
            message = f"data '{path}' is missing (set RBA_DATA_DIR)"
            if os.environ.get("RBA_REQUIRE_DATA") == "1":
                self.fail(message + "; RBA_REQUIRE_DATA=1 makes this an error")
            self.skipTest(message)
        run = pyrba.reconstruct("kitti", path, max_frames=40)
        self.assertEqual(run["frames"], 40)
        self.assertTrue(run["initialised"])
        n = len(run["timestamps"])
        self.assertGreaterEqual(n, 20)
        self.assertEqual(run["positions"].shape, (n, 3))
        self.assertEqual(run["poses"].shape, (n, 4, 4))
        np.testing.assert_array_equal(run["poses"][:, 0:3, 3], run["positions"])
        self.assertTrue(np.all(np.diff(run["timestamps"]) > 0))
        self.assertGreaterEqual(len(run["keyframe_timestamps"]), 2)
        # Refined after the final adjustment: a keyframe's frame is where the map has it.
        at = {t: k for k, t in enumerate(run["timestamps"])}
        for t, pose in zip(run["keyframe_timestamps"], run["keyframe_poses"]):
            if t in at:
                np.testing.assert_allclose(run["poses"][at[t]], pose, atol=1e-9)

    def test_bad_folder_names_it(self):
        with self.assertRaisesRegex(ValueError, "no_such_sequence"):
            pyrba.reconstruct("kitti", "/nonexistent/no_such_sequence")


if __name__ == "__main__":
    unittest.main(argv=sys.argv[:1], verbosity=2)
