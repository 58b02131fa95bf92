# A GitHub Actions workflow for a policy's repository (or a fork of handme): builds handme,
# runs the benchmark on a small suite as a gate, uploads the report and puts the summary on
# the job's page. Copy it to .github/workflows/handme-bench.yml and set the floors from a
# few runs of your own (README: "A CI gate"). `handme bench --fail-under` exits 3 when a rate
# is below its floor, which fails the job after the report has been uploaded.
name: handme bench

on:
  push:
  pull_request:

jobs:
  bench:
    runs-on: ubuntu-24.04
    timeout-minutes: 60
    steps:
      - uses: actions/checkout@v4

      # lavapipe: Vulkan on the CPU, so the benchmark renders headless without a GPU.
      - name: System packages
        run: |
          sudo apt-get update
          sudo apt-get install -y --no-install-recommends mesa-vulkan-drivers libvulkan1

      - uses: dtolnay/rust-toolchain@stable

      # The registry and the build folder; a lock file change starts a fresh cache.
      - uses: actions/cache@v4
        with:
          path: |
            ~/.cargo/registry/index
            ~/.cargo/registry/cache
            ~/.cargo/git/db
            target
          key: handme-${{ runner.os }}-${{ hashFiles('Cargo.lock') }}
          restore-keys: handme-${{ runner.os }}-

      - name: Build
        run: cargo build --release --locked

      # The gate. Replace --retriever with yours, e.g. "external:python3 my_policy.py".
      - name: Bench
        run: |
          ./target/release/handme bench scenes/kitchen_counter.toml scenes/workshop_bench.toml \
            --episodes 10 --seed 0 --jobs 2 --out bench-out \
            --fail-under top1=0.3,e2e=0.25

      - name: Job summary
        if: always()
        run: |
          if [ -f bench-out/summary.md ]; then
            cat bench-out/summary.md >> "$GITHUB_STEP_SUMMARY"
          fi

      - name: Upload the report
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: handme-bench
          path: |
            bench-out/report.html
            bench-out/summary.json
            bench-out/summary.md
            bench-out/results.jsonl
          if-no-files-found: ignore
