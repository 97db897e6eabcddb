//! Which code the solvers' vector loops run, and the processor check that
//! goes with the build.
//!
//! On x86-64 the workspace builds for x86-64-v3 (AVX2 and FMA, Intel Haswell
//! of 2013 and AMD Excavator of 2015 on: `.cargo/config.toml`); a binary
//! built that way checks the processor at start ([`cpu_supported`],
//! [`refuse_old_cpu`]). Two paths
//! exist in such a build: `avx2`, the loops written for eight-lane AVX2
//! vectors (the default), and `scalar`, the same loops lane by lane in plain
//! Rust, which is also the only path of a build for an older x86-64 or for
//! another architecture (aarch64). Both do the same operations in the same
//! order, each rounded once where the other rounds it once (fused
//! multiply-adds in both), so every path gives the same bits: a recording
//! replays the same on any machine. The environment variable [`ENV`] forces
//! a path, so one machine can check them all.

use std::fmt;
use std::str::FromStr;
use std::sync::OnceLock;

/// The environment variable that forces a path: `scalar` or `avx2`.
pub const ENV: &str = "RUTSUBO_SIMD";

/// An implementation of the vector loops.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Path {
    /// Lane by lane in plain Rust (the compiler may still vectorise it).
    Scalar,
    /// Eight-lane AVX2 vectors with FMA (x86-64 builds for x86-64-v3).
    Avx2,
}

/// Whether this build holds the AVX2 path: x86-64 compiled with AVX2 and FMA.
pub(crate) const HAS_AVX2: bool = cfg!(all(
    target_arch = "x86_64",
    target_feature = "avx2",
    target_feature = "fma"
));

impl Path {
    /// The paths this build holds, the default last.
    pub fn compiled() -> &'static [Path] {
        if HAS_AVX2 {
            &[Path::Scalar, Path::Avx2]
        } else {
            &[Path::Scalar]
        }
    }

    /// The path used unless [`ENV`] says otherwise: the fastest compiled.
    pub fn best() -> Path {
        *Self::compiled()
            .last()
            .expect("the scalar path is always compiled")
    }

    /// The name [`ENV`] takes.
    pub fn name(self) -> &'static str {
        match self {
            Path::Scalar => "scalar",
            Path::Avx2 => "avx2",
        }
    }
}

impl fmt::Display for Path {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The paths of this build, for messages: "scalar, avx2".
fn compiled_names() -> String {
    let names: Vec<&str> = Path::compiled().iter().map(|p| p.name()).collect();
    names.join(", ")
}

/// Why no vector path could be chosen: each message names [`ENV`], the
/// value, and the paths this build has.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum SimdError {
    /// AVX2 asked of a build compiled without it.
    #[error(
        "{ENV}=avx2: this build has no AVX2 path (it was compiled for a target \
         without AVX2 and FMA); it has: {have}"
    )]
    NoAvx2 {
        /// The paths this build has.
        have: String,
    },
    /// AVX-512 asked for: there is none.
    #[error(
        "{ENV}=avx512: there is no AVX-512 path (the eight-lane AVX2 code runs on \
         AVX-512 machines too, with the same bits); this build has: {have}"
    )]
    NoAvx512 {
        /// The paths this build has.
        have: String,
    },
    /// A name that is no path.
    #[error("{ENV}={value:?}: not a vector path; this build has: {have}")]
    Unknown {
        /// What was asked for.
        value: String,
        /// The paths this build has.
        have: String,
    },
    /// This processor cannot run this build.
    #[error("{OLD_CPU}")]
    OldCpu,
}

impl FromStr for Path {
    type Err = SimdError;

    /// A path this build holds, by name; an error that names the value and
    /// the paths there are otherwise.
    fn from_str(s: &str) -> Result<Self, SimdError> {
        let have = compiled_names();
        match s.trim().to_ascii_lowercase().as_str() {
            "scalar" => Ok(Path::Scalar),
            "avx2" if HAS_AVX2 => Ok(Path::Avx2),
            "avx2" => Err(SimdError::NoAvx2 { have }),
            "avx512" => Err(SimdError::NoAvx512 { have }),
            other => Err(SimdError::Unknown {
                value: other.to_string(),
                have,
            }),
        }
    }
}

/// The path [`ENV`] asks for, or [`Path::best`] where it is unset or empty.
pub fn from_env() -> Result<Path, SimdError> {
    match std::env::var(ENV) {
        Ok(v) if !v.trim().is_empty() => v.parse(),
        Ok(_) | Err(std::env::VarError::NotPresent) => Ok(Path::best()),
        Err(std::env::VarError::NotUnicode(v)) => Err(SimdError::Unknown {
            value: v.to_string_lossy().into_owned(),
            have: compiled_names(),
        }),
    }
}

/// What a build for x86-64-v3 says on a processor without AVX2 and FMA.
pub const OLD_CPU: &str = "this build needs a processor with AVX2 and FMA (x86-64-v3: Intel \
    Haswell (2013), AMD Excavator (2015) or later), and this one lacks them. Build one for any \
    x86-64 processor (the same results, more slowly): \
    RUSTFLAGS=\"-C target-cpu=x86-64\" cargo build --release";

/// Whether this processor runs this build: a build for x86-64-v3 needs AVX2
/// and FMA. It asks the processor itself (`cpuid`): the standard library's
/// `is_x86_feature_detected!` answers yes, without asking, for every
/// feature the build targets.
#[inline(never)]
pub fn cpu_supported() -> bool {
    #[cfg(all(
        target_arch = "x86_64",
        target_feature = "avx2",
        target_feature = "fma"
    ))]
    {
        use std::arch::x86_64::{__cpuid, __cpuid_count};
        let bit = |word: u32, k: u32| word >> k & 1 == 1;
        let leaf1 = __cpuid(1);
        // AVX and FMA (leaf 1, ECX bits 28 and 12), the system saving the
        // vector registers (OSXSAVE, bit 27), AVX2 (leaf 7, EBX bit 5).
        let avx_fma = bit(leaf1.ecx, 28) && bit(leaf1.ecx, 12) && bit(leaf1.ecx, 27);
        avx_fma && __cpuid(0).eax >= 7 && bit(__cpuid_count(7, 0).ebx, 5)
    }
    #[cfg(not(all(
        target_arch = "x86_64",
        target_feature = "avx2",
        target_feature = "fma"
    )))]
    true
}

/// Writes `rutsubo: ` and [`OLD_CPU`] to standard error and exits with
/// status 1. A program calls [`cpu_supported`] and this first thing, from a
/// `main` that does nothing else: the rest of the program, even the handling
/// of an error value, may use instructions an old processor lacks.
#[cold]
#[inline(never)]
pub fn refuse_old_cpu() -> ! {
    use std::io::Write;
    let mut err = std::io::stderr();
    let _ = err.write_all(b"rutsubo: ");
    let _ = err.write_all(OLD_CPU.as_bytes());
    let _ = err.write_all(b"\n");
    std::process::exit(1)
}

/// [`cpu_supported`] as a result.
pub fn check_cpu() -> Result<(), SimdError> {
    if cpu_supported() {
        Ok(())
    } else {
        Err(SimdError::OldCpu)
    }
}

static SELECTED: OnceLock<Path> = OnceLock::new();

/// Checks the processor and fixes the path from [`ENV`] for the rest of the
/// process (the first call decides). Returns the path in use.
pub fn init() -> Result<Path, SimdError> {
    check_cpu()?;
    let path = from_env()?;
    Ok(*SELECTED.get_or_init(|| path))
}

/// The path the solvers run: fixed by [`init`], or on first use from [`ENV`]
/// (where that is wrong, [`Path::best`], said once on standard error).
pub fn selected() -> Path {
    *SELECTED.get_or_init(|| {
        from_env().unwrap_or_else(|e| {
            eprintln!("{e}; using {}", Path::best());
            Path::best()
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_to_their_paths_and_others_are_named_in_the_error() {
        assert_eq!("scalar".parse::<Path>(), Ok(Path::Scalar));
        assert_eq!(" Scalar ".parse::<Path>(), Ok(Path::Scalar));
        assert_eq!("avx2".parse::<Path>().is_ok(), HAS_AVX2);
        for p in Path::compiled() {
            assert_eq!(p.name().parse::<Path>(), Ok(*p));
        }
        let e = "neon".parse::<Path>().unwrap_err().to_string();
        assert!(
            e.contains("RUTSUBO_SIMD=\"neon\"") && e.contains("scalar"),
            "{e}"
        );
        let e = "avx512".parse::<Path>().unwrap_err().to_string();
        assert!(e.contains("no AVX-512 path"), "{e}");
        assert_eq!(Path::best() == Path::Avx2, HAS_AVX2);
    }

    /// The test binary runs on the machine that built it, so the check passes.
    #[test]
    fn the_building_machine_passes_the_processor_check() {
        assert_eq!(check_cpu(), Ok(()));
    }
}
