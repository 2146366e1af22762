//! Billauer's peak detection as the paper used it (the Python `peakdetect` package's
//! `peakdetect`): walk the signal keeping the running maximum and minimum; a
//! maximum is confirmed once the signal has fallen `delta` below it and the `lookahead`
//! samples from there stay below it; minima likewise; after a maximum only a minimum is
//! looked for and the other way round; the first extremum found is discarded (it is
//! usually where the window happened to start, not a peak).

/// An extremum: its index in the signal and its value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peak {
    pub index: usize,
    pub value: f32,
}

/// The confirmed maxima and minima, in order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Peaks {
    pub maxima: Vec<Peak>,
    pub minima: Vec<Peak>,
}

/// Runs peak detection over `signal`. `lookahead` is at least 1.
pub fn peakdet(signal: &[f32], delta: f32, lookahead: usize) -> Peaks {
    let lookahead = lookahead.max(1);
    let mut peaks = Peaks::default();
    // Which list received the first extremum, to drop it at the end.
    let mut first_was_max: Option<bool> = None;
    let (mut mx, mut mn) = (f32::NEG_INFINITY, f32::INFINITY);
    let (mut mx_at, mut mn_at) = (0usize, 0usize);
    if signal.len() <= lookahead {
        return peaks;
    }
    for i in 0..signal.len() - lookahead {
        let y = signal[i];
        if !y.is_finite() {
            continue;
        }
        if y > mx {
            mx = y;
            mx_at = i;
        }
        if y < mn {
            mn = y;
            mn_at = i;
        }
        let ahead = &signal[i..i + lookahead];
        // A maximum: fallen delta below it, and the look-ahead stays below.
        if mx != f32::INFINITY && y < mx - delta && ahead.iter().all(|&v| v < mx) {
            peaks.maxima.push(Peak {
                index: mx_at,
                value: mx,
            });
            first_was_max.get_or_insert(true);
            // Now only a minimum can come.
            mx = f32::INFINITY;
            mn = f32::INFINITY;
            continue;
        }
        if mn != f32::NEG_INFINITY && y > mn + delta && ahead.iter().all(|&v| v > mn) {
            peaks.minima.push(Peak {
                index: mn_at,
                value: mn,
            });
            first_was_max.get_or_insert(false);
            mn = f32::NEG_INFINITY;
            mx = f32::NEG_INFINITY;
        }
    }
    match first_was_max {
        Some(true) => {
            peaks.maxima.remove(0);
        }
        Some(false) => {
            peaks.minima.remove(0);
        }
        None => {}
    }
    peaks
}
