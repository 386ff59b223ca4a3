//! Helpers shared by the integration tests.

#![deny(unsafe_code)]

use monitor_proc::campaign::DISTURBED;
use shared_types::Scenario;

/// A 60 s square scenario with an optional disturbance block and fault text.
pub fn square(name: &str, disturbed: bool, fault: &str) -> Scenario {
    let text = format!(
        "name = \"{name}\"\nduration_s = 60.0\nseed = 7\n{}\n{fault}",
        if disturbed { DISTURBED } else { "" }
    );
    Scenario::from_toml_str(&text, name).expect("test scenario is valid")
}

/// `[[fault]]` text for a step loss.
pub fn step_fault(motor: u8, loss: f64) -> String {
    format!(
        "[[fault]]\nmotor = {motor}\nkind = \"step\"\nstart_s = 20.0\neffectiveness = {:.3}\n",
        1.0 - loss
    )
}
