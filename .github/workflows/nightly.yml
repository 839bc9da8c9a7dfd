name: nightly reports

on:
  schedule:
    - cron: "17 2 * * *"
  workflow_dispatch:

permissions:
  contents: read

jobs:
  reports:
    runs-on: ubuntu-latest
    timeout-minutes: 120
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - name: Restore the stage cache
        uses: actions/cache@v4
        with:
          path: .gustcache
          key: gustcache-${{ hashFiles('pipelines/**', 'data/**', 'gustcli/**') }}
          restore-keys: |
            gustcache-${{ hashFiles('pipelines/**', 'data/**') }}
            gustcache-
      - name: Install
        run: |
          python -m venv .venv
          . .venv/bin/activate
          pip install -e '.[dask]'
      - name: Keep the previous build for the diff
        run: |
          mkdir -p previous
          if [ -d reports ]; then cp -r reports previous/; fi
      - name: Regenerate every report
        run: |
          . .venv/bin/activate
          gustcli --quiet report --all -j 2
      - name: Metrics changes since the last build
        run: |
          . .venv/bin/activate
          for f in pipelines/*.toml; do
            name=$(basename "$f" .toml)
            if [ -f "previous/reports/$name/metrics.parquet" ]; then
              gustcli metrics diff --campaign "$name" --against previous/reports || true
            fi
          done
      - name: Upload reports
        uses: actions/upload-artifact@v4
        with:
          name: gustcli-reports
          path: reports/
