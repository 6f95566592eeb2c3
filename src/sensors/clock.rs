//! Time for the whole stack: one [`Clock`] trait, a wall clock and a simulated clock.
//!
//! The simulated clock runs in lock step with the pipeline: a wake-up it delivers comes with a
//! [`Hold`], and simulated time does not advance while any hold is alive. A task drops its hold
//! when the work triggered by that wake-up (or by a message carrying a hold) is done. The
//! simulation loop waits for [`SimClock::wait_idle`] before each step, so the pipeline sees the
//! same sequence of events however loaded the machine is, and runs as fast as it can when not
//! paced to real time. With the wall clock, holds are empty and cost nothing: the same code runs
//! on the robot.
//!
//! Replay is a [`SimClock`] set to each logged stamp in turn.

use std::collections::BTreeMap;
use std::future::Future;
use std::pin::Pin;
use std::sync::Arc;
use std::sync::atomic::{AtomicI64, AtomicU64, AtomicUsize, Ordering};
use std::task::{Context, Poll, Waker};

use futures::future::BoxFuture;
use parking_lot::Mutex;
use tokio::sync::Notify;

use crate::types::Stamp;

/// A source of time stamps and wake-ups. Shared (`Arc<dyn Clock>`) by every task.
pub trait Clock: Send + Sync {
    /// The current time.
    fn now(&self) -> Stamp;
    /// Resolves once `now() >= deadline` (at once if already past), or early when the clock
    /// jumps backwards (callers re-check `now()`). The [`Hold`] it yields keeps a simulated
    /// clock still until dropped: drop it when the work this wake-up triggers is done.
    fn sleep_until(&self, deadline: Stamp) -> BoxFuture<'static, Hold>;
    /// A hold taken now: a simulated clock does not advance while it lives (empty for wall
    /// time). Attach one to every message that crosses a channel.
    fn hold(&self) -> Hold;
    /// True for a simulated or replayed clock.
    fn is_simulated(&self) -> bool;
    /// Resolves once at most `own` holds are alive: with `own` the holds the caller itself
    /// keeps, no other work is in flight, so every input of the current instant has arrived.
    /// This is how a stage sees the inputs of one simulated instant in a deterministic order.
    /// Resolves at once for wall time (holds are empty there).
    fn quiescent(&self, _own: usize) -> BoxFuture<'static, ()> {
        Box::pin(std::future::ready(()))
    }
}

/// Counts the work in flight under a simulated clock.
#[derive(Clone, Debug, Default)]
pub struct Activity {
    inner: Arc<ActivityInner>,
}

#[derive(Debug, Default)]
struct ActivityInner {
    busy: AtomicUsize,
    idle: Notify,
}

impl Activity {
    /// A new counter with nothing in flight.
    pub fn new() -> Self {
        Self::default()
    }
    /// Marks one piece of work in flight until the returned hold is dropped.
    pub fn hold(&self) -> Hold {
        self.inner.busy.fetch_add(1, Ordering::SeqCst);
        Hold {
            activity: Some(self.inner.clone()),
        }
    }
    /// Number of holds alive.
    pub fn busy(&self) -> usize {
        self.inner.busy.load(Ordering::SeqCst)
    }
    /// Resolves when no hold is alive.
    pub async fn wait_idle(&self) {
        self.wait_busy_at_most(0).await
    }
    /// Resolves when at most `n` holds are alive.
    pub async fn wait_busy_at_most(&self, n: usize) {
        loop {
            let notified = self.inner.idle.notified();
            tokio::pin!(notified);
            notified.as_mut().enable();
            if self.busy() <= n {
                return;
            }
            notified.await;
        }
    }
}

/// Keeps a simulated clock from advancing while alive; empty (and free) for wall time.
#[derive(Debug, Default)]
#[must_use = "dropping a hold at once lets simulated time run past the work it was meant to cover"]
pub struct Hold {
    activity: Option<Arc<ActivityInner>>,
}

impl Hold {
    /// A hold that holds nothing.
    pub fn none() -> Self {
        Self { activity: None }
    }
    /// True if this hold is keeping a simulated clock still.
    pub fn is_active(&self) -> bool {
        self.activity.is_some()
    }
}

impl Drop for Hold {
    fn drop(&mut self) {
        if let Some(a) = self.activity.take() {
            // Every release wakes the waiters: some wait for zero, a stage for its own count.
            a.busy.fetch_sub(1, Ordering::SeqCst);
            a.idle.notify_waiters();
        }
    }
}

/// Real time: nanoseconds since the Unix epoch; wake-ups from tokio's timer.
#[derive(Clone, Copy, Debug, Default)]
pub struct WallClock;

impl Clock for WallClock {
    fn now(&self) -> Stamp {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
            .unwrap_or(0);
        Stamp { nanos }
    }
    fn sleep_until(&self, deadline: Stamp) -> BoxFuture<'static, Hold> {
        let wait_ns = deadline.nanos.saturating_sub(self.now().nanos).max(0);
        Box::pin(async move {
            tokio::time::sleep(std::time::Duration::from_nanos(wait_ns as u64)).await;
            Hold::none()
        })
    }
    fn hold(&self) -> Hold {
        Hold::none()
    }
    fn is_simulated(&self) -> bool {
        false
    }
}

/// Simulated time, set by its driver (the simulation loop or a log replay). Cheap to clone.
#[derive(Clone, Debug, Default)]
pub struct SimClock {
    inner: Arc<SimInner>,
}

#[derive(Debug, Default)]
struct SimInner {
    now_ns: AtomicI64,
    activity: Activity,
    next_id: AtomicU64,
    sleepers: Mutex<Sleepers>,
}

/// Registered sleepers by (deadline ns, registration order).
type Sleepers = BTreeMap<(i64, u64), Arc<Mutex<Slot>>>;

#[derive(Debug, Default)]
struct Slot {
    fired: bool,
    hold: Option<Hold>,
    waker: Option<Waker>,
}

impl SimClock {
    /// A simulated clock reading `start`.
    pub fn new(start: Stamp) -> Self {
        let c = Self::default();
        c.inner.now_ns.store(start.nanos, Ordering::SeqCst);
        c
    }

    /// Sets the time to `t` and wakes every sleeper whose deadline is reached, each with a hold.
    /// Setting it backwards (a clock-jump fault, a replay restart) wakes every sleeper, so that
    /// each can re-arm against the new time.
    pub fn set_time(&self, t: Stamp) {
        let backwards = self.set_time_quiet(t);
        self.fire(backwards);
    }

    /// Sets the time to `t` without waking anyone yet (the simulation publishes the sensor
    /// data of time `t` first, then calls [`SimClock::fire_due`], so that timers at `t` see
    /// the data of `t`). Returns true if the time went backwards.
    pub fn set_time_quiet(&self, t: Stamp) -> bool {
        let _sleepers = self.inner.sleepers.lock();
        let before = self.inner.now_ns.swap(t.nanos, Ordering::SeqCst);
        t.nanos < before
    }

    /// Wakes every sleeper whose deadline is reached, each with a hold.
    pub fn fire_due(&self) {
        self.fire(false);
    }

    fn fire(&self, fire_all: bool) {
        let mut sleepers = self.inner.sleepers.lock();
        let now = self.inner.now_ns.load(Ordering::SeqCst);
        let keys: Vec<(i64, u64)> = sleepers
            .keys()
            .take_while(|(d, _)| fire_all || *d <= now)
            .copied()
            .collect();
        for k in keys {
            if let Some(slot) = sleepers.remove(&k) {
                let mut s = slot.lock();
                s.fired = true;
                s.hold = Some(self.inner.activity.hold());
                if let Some(w) = s.waker.take() {
                    w.wake();
                }
            }
        }
    }

    /// The earliest deadline anyone is sleeping for.
    pub fn next_deadline(&self) -> Option<Stamp> {
        self.inner
            .sleepers
            .lock()
            .keys()
            .next()
            .map(|(d, _)| Stamp { nanos: *d })
    }

    /// Number of holds alive (work in flight).
    pub fn busy(&self) -> usize {
        self.inner.activity.busy()
    }

    /// Resolves when no hold is alive: everything triggered so far has been processed.
    pub async fn wait_idle(&self) {
        self.inner.activity.wait_idle().await
    }
}

impl Clock for SimClock {
    fn now(&self) -> Stamp {
        Stamp {
            nanos: self.inner.now_ns.load(Ordering::SeqCst),
        }
    }
    fn sleep_until(&self, deadline: Stamp) -> BoxFuture<'static, Hold> {
        Box::pin(SimSleep {
            clock: self.inner.clone(),
            deadline,
            key: None,
            slot: Arc::new(Mutex::new(Slot::default())),
            done: false,
        })
    }
    fn hold(&self) -> Hold {
        self.inner.activity.hold()
    }
    fn is_simulated(&self) -> bool {
        true
    }
    fn quiescent(&self, own: usize) -> BoxFuture<'static, ()> {
        let activity = self.inner.activity.clone();
        Box::pin(async move { activity.wait_busy_at_most(own).await })
    }
}

struct SimSleep {
    clock: Arc<SimInner>,
    deadline: Stamp,
    key: Option<(i64, u64)>,
    slot: Arc<Mutex<Slot>>,
    done: bool,
}

impl Future for SimSleep {
    type Output = Hold;
    fn poll(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<Hold> {
        let this = &mut *self;
        if this.done {
            return Poll::Ready(Hold::none());
        }
        {
            let mut s = this.slot.lock();
            if s.fired {
                this.done = true;
                return Poll::Ready(s.hold.take().unwrap_or_default());
            }
            s.waker = Some(cx.waker().clone());
        }
        if this.key.is_none() {
            let mut sleepers = this.clock.sleepers.lock();
            if this.clock.now_ns.load(Ordering::SeqCst) >= this.deadline.nanos {
                this.done = true;
                return Poll::Ready(this.clock.activity.hold());
            }
            let key = (
                this.deadline.nanos,
                this.clock.next_id.fetch_add(1, Ordering::SeqCst),
            );
            sleepers.insert(key, this.slot.clone());
            this.key = Some(key);
        }
        Poll::Pending
    }
}

impl Drop for SimSleep {
    fn drop(&mut self) {
        if let Some(k) = self.key
            && !self.done
        {
            self.clock.sleepers.lock().remove(&k);
        }
    }
}

/// Periodic wake-ups on any [`Clock`], holding the simulated clock from each tick until the
/// next call to [`Ticker::tick`] (the work of one period). Missed ticks are skipped, not
/// bunched; a backward clock jump re-arms the ticker from the new time.
pub struct Ticker {
    clock: Arc<dyn Clock>,
    period_ns: i64,
    next: Stamp,
    hold: Hold,
}

impl Ticker {
    /// Ticks every `period_s` seconds (clamped to at least 1 us), the first at once.
    ///
    /// The new ticker holds a simulated clock until its first [`Ticker::tick`]: create it
    /// before the simulation starts (before spawning the task that will tick it), so that
    /// simulated time cannot run past a task that has not started yet.
    pub fn new(clock: Arc<dyn Clock>, period_s: f64) -> Self {
        let period_ns = ((period_s * 1e9).round() as i64).max(1_000);
        let next = clock.now();
        let hold = clock.hold();
        Self {
            clock,
            period_ns,
            next,
            hold,
        }
    }
    /// The period in seconds.
    pub fn period_s(&self) -> f64 {
        self.period_ns as f64 * 1e-9
    }
    /// Releases the previous tick's hold, waits for the next tick and returns its time.
    pub async fn tick(&mut self) -> Stamp {
        // Register the wake-up before letting go of the previous hold, so that a simulated
        // clock cannot pass the deadline unseen in between.
        let mut sleep = self.clock.sleep_until(self.next);
        let hold = match futures::poll!(&mut sleep) {
            std::task::Poll::Ready(h) => h,
            std::task::Poll::Pending => {
                self.hold = Hold::none();
                sleep.await
            }
        };
        self.hold = hold;
        let now = self.clock.now();
        if now.nanos >= self.next.nanos {
            let missed = (now.nanos - self.next.nanos) / self.period_ns;
            self.next.nanos += (missed + 1) * self.period_ns;
        } else {
            // Woken early: the clock jumped backwards. Start over from the new time.
            self.next.nanos = now.nanos + self.period_ns;
        }
        now
    }
    /// Releases the hold of the current tick early (before a long await on something else).
    pub fn release(&mut self) {
        self.hold = Hold::none();
    }
}

/// Test support: a runtime on which "lock step does not pace to the wall clock" is checked the
/// same on any machine, however slow (qemu emulates aarch64 10-30x slower than x86_64): tokio's
/// clock is paused, so it moves only when every task waits on a timer (auto-advance, which tokio
/// holds back while a `spawn_blocking` job runs: planning, detection). Its elapsed time over a
/// run is the time the run spent waiting on timers: about the simulated duration when paced
/// (`realtime`), none in lock step. A wall-clock ratio would measure the machine instead.
#[cfg(test)]
#[allow(clippy::expect_used)]
pub(crate) fn paused_clock_runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .start_paused(true)
        .build()
        .expect("tokio runtime")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn secs(s: f64) -> Stamp {
        Stamp::from_secs_f64(s)
    }

    #[tokio::test]
    async fn sim_sleep_fires_only_when_time_reaches_the_deadline_and_holds_the_clock() {
        let clock = SimClock::new(secs(0.0));
        let c: Arc<dyn Clock> = Arc::new(clock.clone());
        let task = tokio::spawn(async move { c.sleep_until(secs(1.0)).await });
        // Let the task register.
        while clock.next_deadline().is_none() {
            tokio::task::yield_now().await;
        }
        clock.set_time(secs(0.5));
        tokio::task::yield_now().await;
        assert!(!task.is_finished());
        assert_eq!(clock.busy(), 0);
        clock.set_time(secs(1.0));
        // The hold is counted from the moment of firing, before the task even runs.
        assert_eq!(clock.busy(), 1);
        let hold = task.await.unwrap();
        assert!(hold.is_active());
        assert_eq!(clock.busy(), 1);
        let idle = tokio::spawn({
            let clock = clock.clone();
            async move { clock.wait_idle().await }
        });
        tokio::task::yield_now().await;
        assert!(!idle.is_finished());
        drop(hold);
        idle.await.unwrap();
        assert_eq!(clock.busy(), 0);
    }

    #[tokio::test]
    async fn dropped_sleep_unregisters_and_releases() {
        let clock = SimClock::new(secs(0.0));
        let mut fut = clock.sleep_until(secs(1.0));
        assert!(futures::poll!(&mut fut).is_pending());
        assert!(clock.next_deadline().is_some());
        drop(fut);
        assert!(clock.next_deadline().is_none());
        // Fired but never polled: the hold goes away with the future.
        let mut fut = clock.sleep_until(secs(2.0));
        assert!(futures::poll!(&mut fut).is_pending());
        clock.set_time(secs(3.0));
        assert_eq!(clock.busy(), 1);
        drop(fut);
        assert_eq!(clock.busy(), 0);
    }

    #[tokio::test]
    async fn ticker_skips_missed_ticks_and_rearms_after_a_backward_jump() {
        let clock = SimClock::new(secs(10.0));
        let mut t = Ticker::new(Arc::new(clock.clone()), 0.1);
        assert_eq!(t.tick().await, secs(10.0));
        // A forward jump of 1.05 s: the next tick comes at once, then on the new grid.
        clock.set_time(secs(11.05));
        assert_eq!(t.tick().await, secs(11.05));
        let mut fut = Box::pin(t.tick());
        assert!(futures::poll!(&mut fut).is_pending());
        assert_eq!(clock.next_deadline(), Some(secs(11.1)));
        clock.set_time(secs(11.1));
        assert_eq!(fut.await, secs(11.1));
        // A backward jump wakes the ticker early and re-arms it from the new time.
        let mut fut = Box::pin(t.tick());
        assert!(futures::poll!(&mut fut).is_pending());
        clock.set_time(secs(5.0));
        assert_eq!(fut.await, secs(5.0));
        let mut fut = Box::pin(t.tick());
        assert!(futures::poll!(&mut fut).is_pending());
        assert_eq!(clock.next_deadline(), Some(secs(5.1)));
        drop(fut);
    }

    #[tokio::test]
    async fn ticker_holds_the_sim_clock_for_one_period_of_work() {
        let clock = SimClock::new(secs(0.0));
        let mut t = Ticker::new(Arc::new(clock.clone()), 0.05);
        t.tick().await;
        assert_eq!(clock.busy(), 1);
        t.release();
        assert_eq!(clock.busy(), 0);
    }

    #[tokio::test]
    async fn wall_clock_sleeps_about_the_requested_time() {
        let c = WallClock;
        let start = c.now();
        let h = c.sleep_until(start.plus_secs(0.02)).await;
        assert!(!h.is_active());
        let waited = c.now().seconds_since(start);
        assert!(waited >= 0.019, "waited {waited} s");
    }
}
