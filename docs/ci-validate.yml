# Minimal GitHub Actions job gating on `neurofmu validate` (copy to .github/workflows/).
# It builds both FMUs, validates them against the stored reference results and publishes the
# JUnit report, so every check shows up as a test case in the job summary.
name: validate-fmus

on:
  push:
  pull_request:

jobs:
  validate:
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - name: Install
        run: python -m pip install -e '.[dev]'
      - name: Build the FMUs
        run: python build_fmu.py --dist dist
      - name: Validate (fails the job when any check fails)
        run: >
          neurofmu validate dist/TwoLinkRobot.fmu dist/NeuroController.fmu
          --reference tests/reference --policy strict --jobs 2
          --junit reports/validate.xml --json reports/validate.json
      - name: Validate the native controller (no reference results of its own)
        run: >
          neurofmu validate dist/NeuroControllerNative.fmu --policy strict --jobs 2
          --junit reports/validate-native.xml
      - name: Keep the reports
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: validate-reports
          path: reports/
      - name: Show the checks as tests
        if: always()
        uses: mikepenz/action-junit-report@v4
        with:
          report_paths: reports/validate.xml
