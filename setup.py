"""Packages of the wheel. Everything else is in pyproject.toml.

The example scenes live in the repository's top-level ``scenes/`` (the documented entry point is
``python -m mbsrail.run scenes/ref.yaml``) and ship as the package data ``mbsrail/scenes/`` so that
an installed mbsrail finds them (mbsrail/scene/examples.py). pyproject.toml's tables can either discover
packages or map one to another folder, not both: hence this file.
"""
from setuptools import find_namespace_packages, find_packages, setup

# scenes/ and its sub-folders; each carries its YAML files and any file a scene refers to
SCENES = ["mbsrail.scenes", *(f"mbsrail.scenes.{p}" for p in find_namespace_packages("scenes"))]

setup(
    packages=[*find_packages(include=["mbsrail*"]), *SCENES],
    package_dir={"mbsrail.scenes": "scenes"},
    package_data={p: ["*.yaml", "*.csv", "*.prw", "*.prr"] for p in SCENES},
)
