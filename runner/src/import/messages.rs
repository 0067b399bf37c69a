//! The FMUs' log messages, one thread's kept as text: both versions' logger callbacks
//! (`abi2.rs`, `abi3.rs`) forward to the `log` facade, and the binary's
//! backend asks [`capture_message`] before it prints; [`capture_messages`] turns that on
//! for one call on one thread (the live scope's check instance, which shows the FMU's
//! reason for a refusal).

/// At most this many messages are kept per capture (later ones are dropped, not
/// printed): a misbehaving FMU that logs in a loop costs no memory.
pub const CAPTURE_LIMIT: usize = 32;

thread_local! {
    /// This thread's FMU messages while a [`Capture`] is active (`None`: not capturing).
    static CAPTURED: std::cell::RefCell<Option<Vec<String>>> = const { std::cell::RefCell::new(None) };
}

/// This thread's FMU messages kept (through the `log` backend's [`capture_message`])
/// instead of printed, from [`Capture::start`] until the guard is dropped (a capture
/// started inside another one hands the outer one back when it ends).
#[derive(Debug)]
pub struct Capture {
    outer: Option<Vec<String>>,
}

impl Capture {
    /// Start keeping this thread's FMU messages.
    pub fn start() -> Self {
        let outer = CAPTURED.with(|c| c.borrow_mut().replace(Vec::new()));
        Capture { outer }
    }

    /// The messages kept so far (and forget them; the capture goes on).
    pub fn take(&self) -> Vec<String> {
        CAPTURED.with(|c| {
            c.borrow_mut()
                .as_mut()
                .map(std::mem::take)
                .unwrap_or_default()
        })
    }
}

impl Drop for Capture {
    fn drop(&mut self) {
        let outer = self.outer.take();
        CAPTURED.with(|c| *c.borrow_mut() = outer);
    }
}

/// Run `f` with the FMU messages logged on this thread kept instead of printed
/// ([`Capture`]): `f`'s result and the messages. Used off the real-time thread, where
/// the FMU's reason for a refusal is wanted as text.
pub fn capture_messages<R>(f: impl FnOnce() -> R) -> (R, Vec<String>) {
    let capture = Capture::start();
    let r = f();
    let messages = capture.take();
    (r, messages)
}

/// For the `log` backends: keep `message` if this thread is inside a [`Capture`] (then
/// `true`: do not print it; at most [`CAPTURE_LIMIT`] are kept). Allocation-free when
/// it is not.
pub fn capture_message(message: &std::fmt::Arguments<'_>) -> bool {
    CAPTURED.with(|c| match c.try_borrow_mut() {
        Ok(mut c) => match c.as_mut() {
            Some(v) => {
                if v.len() < CAPTURE_LIMIT {
                    v.push(message.to_string());
                }
                true
            }
            None => false,
        },
        Err(_) => false,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn captures_nest_and_end() {
        assert!(!capture_message(&format_args!("not captured")));
        let (r, outer) = capture_messages(|| {
            assert!(capture_message(&format_args!("a")));
            let (_, inner) = capture_messages(|| capture_message(&format_args!("b")));
            assert_eq!(inner, ["b"]);
            assert!(capture_message(&format_args!("c")));
            7
        });
        assert_eq!((r, outer), (7, vec!["a".to_string(), "c".to_string()]));
        assert!(!capture_message(&format_args!("not captured")));
        let (_, many) = capture_messages(|| {
            for i in 0..100 {
                assert!(capture_message(&format_args!("{i}")));
            }
        });
        assert_eq!(many.len(), CAPTURE_LIMIT);
        assert_eq!(many[CAPTURE_LIMIT - 1], (CAPTURE_LIMIT - 1).to_string());
    }
}
