//! A team of threads that run one computation together, each on its own part,
//! meeting at a spinning barrier between phases. It is for solves whose
//! passes are too short for a fork-join each: waking a sleeping pool thread
//! costs tens of microseconds on a shared machine, a pass of the pressure
//! solve at 50,000 cells about a hundred.
//!
//! The first member runs on the calling thread. Each other is offered to the
//! rayon pool, whose threads are most often still awake from the pass before
//! and take it within tens of microseconds; one that no pool thread has taken after
//! [`PICKUP`] runs on a thread started for it, since a member must never
//! wait at the barrier for a partner that a busy pool has not started. (A
//! thread started for every solve, as before, was taken up 184 µs after the
//! call, median, on a 2-core virtual machine: a tenth of a team solve at
//! 63,000 cells.) What members share goes through mailboxes they lock once a
//! phase, never inside a loop over cells.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Condvar, Mutex, RwLock, RwLockReadGuard, RwLockWriteGuard};
use std::time::{Duration, Instant};

/// How long a waiting member spins before it sleeps. Members that run side
/// by side meet within microseconds; a partner that is late by more was
/// most likely taken off its core (by the system or, on a virtual machine,
/// by the host), and spinning for it would only burn the core it needs.
const SPIN: Duration = Duration::from_micros(50);

/// A reusable barrier for a fixed number of members that spins for a short
/// while, then sleeps. A member that panics poisons it, and every member
/// waiting at it or arriving later panics too, so a failed member never
/// leaves the others waiting.
#[derive(Debug, Default)]
pub struct Barrier {
    members: usize,
    arrived: AtomicUsize,
    generation: AtomicUsize,
    poisoned: AtomicBool,
    /// Members asleep in [`Self::wait`], and what they sleep on.
    sleepers: AtomicUsize,
    lock: Mutex<()>,
    wake: Condvar,
}

impl Barrier {
    /// A barrier for `members` members (at least one).
    pub fn new(members: usize) -> Self {
        Self {
            members: members.max(1),
            ..Self::default()
        }
    }

    /// Members this barrier waits for.
    pub fn members(&self) -> usize {
        self.members
    }

    /// Returns when every member has called `wait` as often as this one.
    pub fn wait(&self) {
        if self.members <= 1 {
            return;
        }
        let generation = self.generation.load(Ordering::SeqCst);
        if self.arrived.fetch_add(1, Ordering::AcqRel) + 1 == self.members {
            // Reset before releasing: a released member may arrive again at once.
            self.arrived.store(0, Ordering::Relaxed);
            self.generation.fetch_add(1, Ordering::SeqCst);
            if self.sleepers.load(Ordering::SeqCst) > 0 {
                let _guard = self.lock.lock().unwrap_or_else(|e| e.into_inner());
                self.wake.notify_all();
            }
            return;
        }
        let passed = || self.generation.load(Ordering::SeqCst) != generation;
        let start = Instant::now();
        let mut spins = 0u32;
        while !passed() {
            self.check_poison();
            spins += 1;
            if spins.is_multiple_of(64) && start.elapsed() > SPIN {
                self.sleep_until(passed);
                return;
            }
            std::hint::spin_loop();
        }
    }

    /// Sleeps until `passed`: the last member to arrive wakes sleepers after
    /// it moved the generation on (and sees them, as they count themselves
    /// before they look at it for the last time).
    fn sleep_until(&self, passed: impl Fn() -> bool) {
        let mut guard = self.lock.lock().unwrap_or_else(|e| e.into_inner());
        self.sleepers.fetch_add(1, Ordering::SeqCst);
        while !passed() {
            self.check_poison();
            // The timeout only bounds a wake-up lost to a panicking member.
            guard = self
                .wake
                .wait_timeout(guard, Duration::from_millis(5))
                .unwrap_or_else(|e| e.into_inner())
                .0;
        }
        self.sleepers.fetch_sub(1, Ordering::SeqCst);
    }

    fn check_poison(&self) {
        assert!(
            !self.poisoned.load(Ordering::Relaxed),
            "another member of the team panicked"
        );
    }

    /// Forgets a failed run: no one arrived, no one asleep, not poisoned.
    fn reset(&self) {
        self.arrived.store(0, Ordering::SeqCst);
        self.sleepers.store(0, Ordering::SeqCst);
        self.poisoned.store(false, Ordering::SeqCst);
    }
}

/// Poisons the barrier when the member holding it unwinds.
struct PoisonOnPanic<'a>(&'a Barrier);

impl Drop for PoisonOnPanic<'_> {
    fn drop(&mut self) {
        if std::thread::panicking() {
            self.0.poisoned.store(true, Ordering::Relaxed);
        }
    }
}

/// How long the first member waits for the pool to take the others before
/// it starts threads for them. In the FLIP dam break the pool took them 15-65
/// µs after the call (10th to 90th percentile), so this passes by only a pool
/// busy with other work (the camera's conversion, say), and bounds what that
/// costs a solve.
const PICKUP: Duration = Duration::from_micros(500);

/// Runs `f(member, part)` for every part at once: the first on the calling
/// thread, each other on a rayon pool thread or, when none takes it within
/// [`PICKUP`], on a thread of its own. `barrier` must be made for as many
/// members as there are parts. Returns when all have finished; a member's
/// panic reaches the caller.
pub fn run<P: Send>(barrier: &Barrier, parts: Vec<P>, f: &(impl Fn(usize, P) + Sync)) {
    assert_eq!(barrier.members(), parts.len().max(1), "one part per member");
    barrier.reset();
    let mut parts = parts.into_iter();
    let first = parts.next();
    // Each other member's part, taken once: by a pool thread or a started one.
    let others: Vec<Mutex<Option<P>>> = parts.map(|p| Mutex::new(Some(p))).collect();
    let take =
        |k: usize| -> Option<P> { others[k].lock().unwrap_or_else(|e| e.into_inner()).take() };
    let member = |k: usize, part: P| {
        let _poison = PoisonOnPanic(barrier);
        f(k + 1, part)
    };
    let waiting = AtomicUsize::new(others.len());
    rayon::in_place_scope(|pool| {
        for k in 0..others.len() {
            let (take, member, waiting) = (&take, &member, &waiting);
            pool.spawn(move |_| {
                if let Some(part) = take(k) {
                    waiting.fetch_sub(1, Ordering::SeqCst);
                    member(k, part);
                }
            });
        }
        let start = Instant::now();
        while waiting.load(Ordering::SeqCst) > 0 && start.elapsed() < PICKUP {
            std::hint::spin_loop();
        }
        std::thread::scope(|scope| {
            for k in 0..others.len() {
                let Some(part) = take(k) else { continue };
                let started = std::thread::Builder::new()
                    .name("team-member".into())
                    .spawn_scoped(scope, move || member(k, part));
                if let Err(e) = started {
                    // The others would wait for this member for ever.
                    barrier.poisoned.store(true, Ordering::Relaxed);
                    panic!("cannot start a team thread: {e}");
                }
            }
            if let Some(part) = first {
                let _poison = PoisonOnPanic(barrier);
                f(0, part);
            }
        });
    });
}

/// A value members publish and read back, locked once a phase.
pub fn read<T>(lock: &RwLock<T>) -> RwLockReadGuard<'_, T> {
    // A panicking member poisons the barrier too; the data is plain numbers.
    lock.read().unwrap_or_else(|e| e.into_inner())
}

/// The writing side of [`read`].
pub fn write<T>(lock: &RwLock<T>) -> RwLockWriteGuard<'_, T> {
    lock.write().unwrap_or_else(|e| e.into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn members_meet_at_every_phase() {
        let barrier = Barrier::new(3);
        let count = AtomicUsize::new(0);
        run(&barrier, vec![(); 3], &|member, ()| {
            for phase in 1..=200 {
                // Uneven work, so that some members wait long enough to sleep.
                if phase % 50 == member {
                    std::thread::sleep(Duration::from_millis(1));
                }
                count.fetch_add(1, Ordering::SeqCst);
                barrier.wait();
                assert_eq!(count.load(Ordering::SeqCst), 3 * phase, "phase {phase}");
                barrier.wait();
            }
        });
        assert_eq!(count.load(Ordering::SeqCst), 600);
    }

    #[test]
    fn the_barrier_holds_under_random_delays_for_one_to_four_members() {
        // Many short phases with delays drawn at random per member and phase
        // (none, a spin, a yield, now and then a sleep long enough to put the
        // others to sleep), for every team size up to four and over many runs
        // on one barrier: after each meeting every member has counted the
        // phase, and no member is a phase ahead before the next meeting.
        for members in 1..=4 {
            let barrier = Barrier::new(members);
            for run_index in 0..5u32 {
                let count = AtomicUsize::new(0);
                let phases = 400;
                run(&barrier, (0..members).collect(), &|member, _| {
                    let seed = 1 + member as u32 * 7919 + run_index * 104_729 + members as u32;
                    let mut draw = crate::testing::uniform(seed);
                    for phase in 1..=phases {
                        let r = draw();
                        if r < 0.01 {
                            std::thread::sleep(Duration::from_micros(200 + (r * 8e4) as u64));
                        } else if r < 0.2 {
                            std::thread::yield_now();
                        } else if r < 0.5 {
                            for _ in 0..(r * 2000.0) as u32 {
                                std::hint::spin_loop();
                            }
                        }
                        count.fetch_add(1, Ordering::SeqCst);
                        barrier.wait();
                        assert_eq!(
                            count.load(Ordering::SeqCst),
                            members * phase,
                            "{members} members, run {run_index}, phase {phase}"
                        );
                        barrier.wait();
                    }
                });
                assert_eq!(count.load(Ordering::SeqCst), members * phases);
            }
        }
    }

    #[test]
    fn a_team_runs_while_every_other_pool_thread_is_busy() {
        // One of the two pool threads is held until the team has finished:
        // the other member must run on a thread started for it.
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let (held, release, gave_up) = (
            AtomicBool::new(false),
            AtomicBool::new(false),
            AtomicBool::new(false),
        );
        pool.in_place_scope(|s| {
            s.spawn(|_| {
                held.store(true, Ordering::SeqCst);
                let start = Instant::now();
                while !release.load(Ordering::SeqCst) {
                    if start.elapsed() > Duration::from_secs(10) {
                        gave_up.store(true, Ordering::SeqCst);
                        break;
                    }
                    std::thread::sleep(Duration::from_micros(100));
                }
            });
            while !held.load(Ordering::SeqCst) {
                std::thread::yield_now();
            }
            let barrier = Barrier::new(2);
            let count = AtomicUsize::new(0);
            pool.install(|| {
                run(&barrier, vec![(); 2], &|_, ()| {
                    for _ in 0..50 {
                        count.fetch_add(1, Ordering::SeqCst);
                        barrier.wait();
                    }
                })
            });
            assert_eq!(count.load(Ordering::SeqCst), 100);
            // The held thread was still held, so the team did not need it.
            assert!(
                !gave_up.load(Ordering::SeqCst),
                "the team waited for the pool"
            );
            release.store(true, Ordering::SeqCst);
        });
    }

    #[test]
    fn a_member_that_panics_ends_the_run_instead_of_hanging_it() {
        let barrier = Barrier::new(3);
        let outcome = std::panic::catch_unwind(|| {
            run(&barrier, vec![(); 3], &|member, ()| {
                barrier.wait();
                if member == 2 {
                    panic!("member 2 fails");
                }
                // The others wait for member 2 at the next meeting.
                barrier.wait();
            })
        });
        assert!(outcome.is_err(), "the panic reaches the caller");
        // The barrier is fit for the next run.
        run(&barrier, vec![(); 3], &|_, ()| barrier.wait());
    }
}
