//! Settings with a fixed set of named values (the backend, the precision, the PSO's topology
//! and boundary rule): each value's name as the CLI, the configuration and Python spell it,
//! and what it means. The command line turns these into its flags' values; nothing here
//! depends on how flags are parsed.

/// A setting whose values are a fixed list of names.
pub trait Choice: Copy + PartialEq + 'static {
    /// Every value, in the order `--help` lists them.
    const ALL: &'static [Self];
    /// The value's name.
    fn name(self) -> &'static str;
    /// What the value means (`--help`); None: listed bare.
    fn help(self) -> Option<&'static str> {
        None
    }
}

/// The value named `s`, or why not: `'s' is not one of 'a', 'b'`.
pub fn parse_choice<T: Choice>(s: &str) -> Result<T, String> {
    T::ALL
        .iter()
        .copied()
        .find(|v| v.name() == s)
        .ok_or_else(|| {
            let names: Vec<String> = T::ALL.iter().map(|v| format!("'{}'", v.name())).collect();
            format!("'{s}' is not one of {}", names.join(", "))
        })
}
