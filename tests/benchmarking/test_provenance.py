"""The provenance recorded in every result file."""

from __future__ import annotations

from importlib import metadata

from lerobot_tcfmp.benchmarking.provenance import machine_info, package_versions


def test_package_versions_match_installed_and_none_for_missing():
    versions = package_versions(("torch", "lerobot", "no-such-distribution-tcfmp"))
    assert versions["torch"] == metadata.version("torch")
    assert versions["lerobot"] == metadata.version("lerobot")
    assert versions["no-such-distribution-tcfmp"] is None


def test_machine_info_records_the_simulator_and_lerobot_versions():
    info = machine_info("cpu")
    assert info["device"] == "cpu"
    assert info["packages"]["mujoco"] == metadata.version("mujoco")
    assert info["packages"]["lerobot"] == metadata.version("lerobot")
