//! What the hand-written benches (`curve`, `threads`, `sizes`) share; each
//! includes it with `mod common;`.

/// The median of `v`, sorting it in place (NaN when it is empty).
pub fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// The filter words `cargo bench` passes on (`cargo bench -- flip`), without
/// the criterion-style flags it adds (`--bench`).
pub fn filter_words() -> Vec<String> {
    std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect()
}

/// Whether `words` leave the bench `name` to run: none, or one that is part
/// of the name (a filter naming another bench skips this one).
pub fn names(words: &[String], name: &str) -> bool {
    words.is_empty() || words.iter().any(|w| name.contains(w.as_str()))
}
