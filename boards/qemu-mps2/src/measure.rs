//! Budgets measured on the target: instructions (SysTick under QEMU's
//! `-icount`) and stack depth (a painted stack).

use cortex_m::peripheral::syst::SystClkSource;
use cortex_m::peripheral::SYST;

/// Instructions per SysTick tick under `-icount shift=0`: QEMU then advances
/// virtual time by 1 ns per instruction, and the mps2 boards clock SysTick
/// (processor clock source) at 25 MHz, one tick per 40 ns.
/// `InstructionClock::check` measures a loop of known length to confirm it.
pub const INSNS_PER_TICK: u64 = 40;

/// SysTick as a free-running 24-bit down counter.
pub struct InstructionClock {
    syst: SYST,
}

impl InstructionClock {
    pub fn new(mut syst: SYST) -> Self {
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(0x00FF_FFFF);
        syst.clear_current();
        syst.enable_counter();
        Self { syst }
    }

    /// The counter now.
    #[inline(always)]
    pub fn now(&self) -> u32 {
        let _ = &self.syst;
        SYST::get_current()
    }

    /// Instructions from `start` to now (spans shorter than 2^24 ticks,
    /// 671 million instructions).
    #[inline(always)]
    pub fn insns_since(&self, start: u32) -> u64 {
        u64::from(start.wrapping_sub(self.now()) & 0x00FF_FFFF) * INSNS_PER_TICK
    }

    /// Measures a loop of exactly `2 * iterations` instructions (`subs`, `bne`).
    pub fn check(&self, iterations: u32) -> u64 {
        let start = self.now();
        // SAFETY: the loop only decrements a register it owns until it is 0;
        // it reads and writes no memory and leaves the stack alone.
        unsafe {
            core::arch::asm!(
                "2:",
                "subs {n}, #1",
                "bne 2b",
                n = inout(reg) iterations => _,
                options(nomem, nostack),
            );
        }
        self.insns_since(start)
    }
}

const PAINT: u32 = 0x5AFE_57AC;

extern "C" {
    /// cortex-m-rt: the top of the stack (end of RAM).
    static _stack_start: u32;
    /// cortex-m-rt: the end of the statics; the stack may grow down to here.
    static __sheap: u32;
}

fn stack_top() -> usize {
    core::ptr::addr_of!(_stack_start) as usize
}

/// A painted stack: what is below the stack pointer now gets a pattern, and
/// the deepest word that lost it tells how deep the stack went since.
pub struct StackProbe {
    floor: usize,
    base: usize,
}

impl StackProbe {
    /// Paints `bytes` of free stack below the caller (inlined, so that the
    /// stack pointer read is the caller's).
    #[inline(always)]
    pub fn paint(bytes: usize) -> Self {
        let sp = cortex_m::register::msp::read() as usize;
        let heap_end = core::ptr::addr_of!(__sheap) as usize;
        let floor = sp.saturating_sub(bytes).max(heap_end) & !3;
        // Leave the words just below the caller's stack pointer alone.
        let ceiling = sp - 64;
        let mut at = floor;
        while at < ceiling {
            // SAFETY: [floor, ceiling) lies between the end of the statics
            // (`__sheap`: there is no heap) and below the current stack
            // pointer: memory nothing owns (Cortex-M has no red zone, and no
            // interrupt is enabled), and `at` stays word aligned.
            unsafe { core::ptr::write_volatile(at as *mut u32, PAINT) };
            at += 4;
        }
        Self { floor, base: sp }
    }

    /// Deepest stack use since `paint`, in bytes below the painter's stack
    /// pointer.
    #[inline(never)]
    pub fn used(&self) -> usize {
        let mut at = self.floor;
        // SAFETY: reads aligned words of RAM between the statics' end and the
        // painter's stack pointer; the firmware is single-threaded and no
        // interrupt writes them concurrently.
        while at < self.base && unsafe { core::ptr::read_volatile(at as *const u32) } == PAINT {
            at += 4;
        }
        self.base - at
    }

    /// Depth of the painter's stack pointer below the top of the stack.
    pub fn base_depth(&self) -> usize {
        stack_top() - self.base
    }
}
