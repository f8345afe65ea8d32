//! Criterion benchmarks for the vff workspace live in `benches/benches/`; this library is empty
//! on purpose so that the bench targets have a package to belong to.
