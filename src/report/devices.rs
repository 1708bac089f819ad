//! `devices`: the adapter table.

use crate::eval::gpu::AdapterSummary;

/// One row per adapter under a header, or a line saying there is none.
pub fn text(all: &[AdapterSummary]) -> String {
    if all.is_empty() {
        return "no GPU adapter found\n".to_string();
    }
    let mut s = format!(
        "{:<44} {:<8} {:<14} {:<4} {}\n",
        "name", "backend", "type", "f64", "driver"
    );
    for d in all {
        s.push_str(&format!(
            "{:<44} {:<8} {:<14} {:<4} {}\n",
            d.name,
            d.backend,
            d.device_type,
            if d.f64 { "yes" } else { "no" },
            d.driver
        ));
    }
    s
}
