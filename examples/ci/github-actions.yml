# .github/workflows/dp-watch-circle.yml: check the DP design on every change to vessels or gains.
name: dp-watch-circle
on:
  pull_request:
    paths: ["campaigns/**", "data/vessels/**"]
jobs:
  watch-circle:
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
      - uses: dtolnay/rust-toolchain@stable
      # dpmc checked out (or vendored) at vendor/dpmc; install it as your project does.
      - run: cargo install --path vendor/dpmc --locked
      - run: sh examples/ci/check-watch-circle.sh campaigns/my-vessel.toml baseline/my-vessel 0.125 40
      - if: always()
        uses: actions/upload-artifact@v4
        with:
          name: dpmc-results
          path: results/ci
