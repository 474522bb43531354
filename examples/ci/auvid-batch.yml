# GitHub Actions: re-identify every payload configuration whenever logs change, design the
# gains, and fail the pipeline when a configuration's margins fall below the gates in the
# manifest. Copy to .github/workflows/ in the repository that holds your logs and configs.
name: pitch-controller
on:
  push:
    paths: ["logs/**", "configs/**"]
  pull_request:
    paths: ["logs/**", "configs/**"]
  workflow_dispatch:

jobs:
  auvid-batch:
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - name: Install auvid
        run: pip install "auvid @ git+https://github.com/your-org/auvid"   # or a pinned release
      - name: Fit, design and gate every payload configuration
        id: batch
        # exit 0: all good; 1: a configuration failed to run; 3: a gate failed
        run: |
          set +e
          auvid batch configs/payloads.toml --out reports/batch --junit reports/junit.xml
          echo "code=$?" >> "$GITHUB_OUTPUT"
      - name: HTML report
        if: always()
        run: auvid report reports/batch/summary.json --html reports/batch/index.html
      - name: Job summary
        if: always()
        run: cat reports/batch/summary.md >> "$GITHUB_STEP_SUMMARY"
      - name: Publish the JUnit results
        if: always()
        uses: mikepenz/action-junit-report@v4
        with:
          report_paths: reports/junit.xml
      - uses: actions/upload-artifact@v4
        if: always()
        with:
          name: auvid-reports
          path: reports/
      - name: Fail on a failed run or gate
        if: steps.batch.outputs.code != '0'
        run: exit ${{ steps.batch.outputs.code }}
