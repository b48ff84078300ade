//! `settings!`: a model's settings declared once, one line each, in the manner of
//! `export_fmi2!` (a `macro_rules!` table), and everything the FMI layers need generated from
//! it: the parameter struct with its defaults, the value references, the variable-table rows
//! (FMI 2.0 as written, FMI 3.0 derived from them by `crate::fmi3::table`), the get and set
//! code, the single-field range checks, and which initial unknowns each setting feeds.
//!
//! ```text
//! crate::settings! {
//!     /// The parameters as the importer sets them.
//!     pub struct Parameters;
//!     /// Their value references.
//!     pub mod vr;
//!     /// The model's groups of initial unknowns whose dependencies the settings declare.
//!     pub enum Feeds { K }
//!     // name (CONST = value reference): kind = start, bounds, unit, variability, structural?,
//!     //     groups fed, "description";
//!     horizon (HORIZON = 1): Integer = 24, [1, 48], None, Fixed, structural, [K], "Prediction horizon";
//!     epsilon (EPSILON = 30): Real = 0.2, [1e-9, 0.999999], None, Fixed, plain, [K], "Violation level";
//!     strategy (STRATEGY = 0): Strategy = Strategy::Scenario, -, None, Fixed, plain, [K], "Strategy";
//! }
//! ```
//!
//! - **kind**: `Real` (an `f64` field), `Integer` (`i32`), `Boolean` (`bool`), `String` (a
//!   `String` field whose start is a `&'static str`), or the name of a type implementing
//!   [`FmuEnum`]: an FMI Enumeration whose items the type lists, its code the FMI value.
//! - **bounds**: `[min, max]` (declared in the XML, enforced by the FMI layers on exit from
//!   Initialization Mode and on every restored FMU state, and by [`check_ranges`] of the
//!   generated struct), or `-`.
//! - **structural**: `structural` (FMI 3.0 `structuralParameter`, set in Configuration Mode)
//!   or `plain`.
//! - **groups fed**: the variants of the model's own enum (declared in the table's header, so
//!   each model names its own initial unknowns) whose initial values depend on the setting,
//!   `[]` for none. What a group means, and which outputs depend on it, the model says in its
//!   `FmuModel::dependencies`, from `feeding(group)`.
//!
//! [`check_ranges`]: #generated
//!
//! # Generated
//!
//! `pub struct Parameters { pub name: kind, ... }` with `Default` (the start values) and
//! `Serialize`/`Deserialize`; `pub mod vr { pub const CONST: u32 = value reference; ... }`;
//! `pub enum Feeds { ... }` (`Debug`, `Clone`, `Copy`, `PartialEq`, `Eq`); and on the struct:
//!
//! - `rows() -> Vec<Variable>`: the variable-table rows of the settings, in table order;
//! - `get_real`, `set_real`, `get_integer`, `set_integer`, `get_boolean`, `set_boolean`,
//!   `get_string`, `set_string`: the value of a setting by value reference, `None` (or `false`
//!   for a set) when the reference is no setting of that type; an Enumeration is read and set
//!   as its code (the layer has checked the code is an item);
//! - `feeding(group) -> Vec<&'static str>`: the settings that feed a group, in table order;
//! - `check_ranges() -> Result<(), String>`: every declared bound, the error naming the
//!   setting, its value and the range.
//!
//! Adding a setting is one line here plus its use in the model.

use super::model::{Start, Variable};

/// One item of an FMI Enumeration type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EnumItem {
    /// The item's name (FMI `Item name`).
    pub name: &'static str,
    /// Its value (FMI `Item value`), the code get and set move.
    pub value: i32,
    /// One line for the XML.
    pub description: &'static str,
}

/// An FMI Enumeration type: the `SimpleType` (FMI 2.0) or `EnumerationType` (FMI 3.0) that an
/// Enumeration variable declares as its `declaredType`.
#[derive(Debug)]
pub struct EnumType {
    /// The type's name in the XML.
    pub name: &'static str,
    /// One line for the XML.
    pub description: &'static str,
    /// The items, in the order of their values.
    pub items: &'static [EnumItem],
}

impl EnumType {
    /// The item of value `code`, if there is one.
    pub fn item(&self, code: i32) -> Option<&'static EnumItem> {
        self.items.iter().find(|i| i.value == code)
    }

    /// The item named `name`, if there is one.
    pub fn by_name(&self, name: &str) -> Option<&'static EnumItem> {
        self.items.iter().find(|i| i.name == name)
    }

    /// "0 scenario, 1 deterministic-climatology, ...", for messages and descriptions.
    pub fn listing(&self) -> String {
        self.items
            .iter()
            .map(|i| format!("{} {}", i.value, i.name))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// A Rust enum exposed as an FMI Enumeration: its items (names, codes, descriptions) are
/// declared once, by the type, and the XML, the checks and the get/set code read them.
pub trait FmuEnum: Copy + PartialEq + Sized + 'static {
    /// The Enumeration type.
    const TYPE: &'static EnumType;

    /// The value of `self` among [`FmuEnum::TYPE`]'s items.
    fn code(self) -> i32;

    /// The variant of an item's value, if it is one.
    fn from_code(code: i32) -> Option<Self>;

    /// The item's name.
    fn item_name(self) -> &'static str {
        Self::TYPE.item(self.code()).map_or("?", |i| i.name)
    }
}

/// Declares a Rust enum's FMI Enumeration: its type name, description, and one item per
/// variant with its code, its name (an expression, usually the enum's own name of the
/// variant) and its description.
///
/// ```text
/// crate::fmu_enum! {
///     Strategy, "Strategy", "Where the horizon's inflow comes from" {
///         Scenario = 0, Strategy::Scenario.name(), "K sampled scenarios";
///     }
/// }
/// ```
#[macro_export]
macro_rules! fmu_enum {
    ($ty:ty, $type_name:literal, $type_description:literal {
        $($variant:path = $code:literal, $name:expr, $description:literal;)+
    }) => {
        impl $crate::fmi::settings::FmuEnum for $ty {
            const TYPE: &'static $crate::fmi::settings::EnumType =
                &$crate::fmi::settings::EnumType {
                    name: $type_name,
                    description: $type_description,
                    items: &[$($crate::fmi::settings::EnumItem {
                        name: $name,
                        value: $code,
                        description: $description,
                    }),+],
                };

            fn code(self) -> i32 {
                match self {
                    $($variant => $code,)+
                }
            }

            fn from_code(code: i32) -> Option<Self> {
                match code {
                    $($code => Some($variant),)+
                    _ => None,
                }
            }
        }
    };
}

/// The row of an Enumeration setting.
pub fn enumeration_row<E: FmuEnum>(row: Variable, start: E) -> Variable {
    Variable {
        start: Start::Enumeration(start.code()),
        enumeration: Some(E::TYPE),
        ..row
    }
}

/// `Err` naming the setting, its value and its range unless `min <= value <= max` (a NaN is
/// refused too).
pub fn check_range(name: &str, value: f64, min: f64, max: f64) -> Result<(), String> {
    if min <= value && value <= max {
        Ok(())
    } else {
        Err(format!(
            "parameter {name} = {} is outside its declared range [{}, {}]",
            crate::text::short_number(value),
            crate::text::short_number(min),
            crate::text::short_number(max)
        ))
    }
}

/// The table (see the module documentation).
#[macro_export]
macro_rules! settings {
    // The Rust type of a kind.
    (@type Real) => { f64 };
    (@type Integer) => { i32 };
    (@type Boolean) => { bool };
    (@type String) => { ::std::string::String };
    (@type $enum:ident) => { $enum };

    // The default value from the start constant.
    (@default String, $start:expr) => { ::std::string::String::from($start) };
    (@default $kind:ident, $start:expr) => { $start };

    // The row.
    (@row Real, $row:expr, $start:expr) => {
        $crate::fmi::model::Variable { start: $crate::fmi::model::Start::Real($start), ..$row }
    };
    (@row Integer, $row:expr, $start:expr) => {
        $crate::fmi::model::Variable { start: $crate::fmi::model::Start::Integer($start), ..$row }
    };
    (@row Boolean, $row:expr, $start:expr) => {
        $crate::fmi::model::Variable { start: $crate::fmi::model::Start::Boolean($start), ..$row }
    };
    (@row String, $row:expr, $start:expr) => {
        $crate::fmi::model::Variable { start: $crate::fmi::model::Start::String($start), ..$row }
    };
    (@row $enum:ident, $row:expr, $start:expr) => {
        $crate::fmi::settings::enumeration_row::<$enum>($row, $start)
    };
    (@bounds $row:expr, -) => { $row };
    (@bounds $row:expr, [$min:expr, $max:expr]) => { $row.bounded($min as f64, $max as f64) };
    (@structural $row:expr, structural) => { $row.structural() };
    (@structural $row:expr, plain) => { $row };

    // The range check of one setting.
    (@check $self:ident, $name:ident, -) => {};
    (@check $self:ident, $name:ident, [$min:expr, $max:expr]) => {
        $crate::fmi::settings::check_range(
            stringify!($name), $self.$name as f64, $min as f64, $max as f64,
        )?;
    };

    // Get and set by kind: a kind other than the one asked for is skipped.
    (@get_real $self:ident, $vr:ident, $VR:expr, $name:ident, Real) => {
        if $vr == $VR { return Some($self.$name); }
    };
    (@get_real $($rest:tt)*) => {};
    (@set_real $self:ident, $vr:ident, $v:ident, $VR:expr, $name:ident, Real) => {
        if $vr == $VR { $self.$name = $v; return true; }
    };
    (@set_real $($rest:tt)*) => {};
    (@get_integer $self:ident, $vr:ident, $VR:expr, $name:ident, Integer) => {
        if $vr == $VR { return Some($self.$name); }
    };
    (@get_integer $self:ident, $vr:ident, $VR:expr, $name:ident, Real) => {};
    (@get_integer $self:ident, $vr:ident, $VR:expr, $name:ident, Boolean) => {};
    (@get_integer $self:ident, $vr:ident, $VR:expr, $name:ident, String) => {};
    (@get_integer $self:ident, $vr:ident, $VR:expr, $name:ident, $enum:ident) => {
        if $vr == $VR {
            return Some($crate::fmi::settings::FmuEnum::code($self.$name));
        }
    };
    (@set_integer $self:ident, $vr:ident, $v:ident, $VR:expr, $name:ident, Integer) => {
        if $vr == $VR { $self.$name = $v; return true; }
    };
    (@set_integer $self:ident, $vr:ident, $v:ident, $VR:expr, $name:ident, Real) => {};
    (@set_integer $self:ident, $vr:ident, $v:ident, $VR:expr, $name:ident, Boolean) => {};
    (@set_integer $self:ident, $vr:ident, $v:ident, $VR:expr, $name:ident, String) => {};
    (@set_integer $self:ident, $vr:ident, $v:ident, $VR:expr, $name:ident, $enum:ident) => {
        if $vr == $VR {
            // The layer has checked the code against the items; any other leaves it as it is.
            return match <$enum as $crate::fmi::settings::FmuEnum>::from_code($v) {
                Some(value) => { $self.$name = value; true }
                None => false,
            };
        }
    };
    (@get_boolean $self:ident, $vr:ident, $VR:expr, $name:ident, Boolean) => {
        if $vr == $VR { return Some($self.$name); }
    };
    (@get_boolean $($rest:tt)*) => {};
    (@set_boolean $self:ident, $vr:ident, $v:ident, $VR:expr, $name:ident, Boolean) => {
        if $vr == $VR { $self.$name = $v; return true; }
    };
    (@set_boolean $($rest:tt)*) => {};
    (@get_string $self:ident, $vr:ident, $VR:expr, $name:ident, String) => {
        if $vr == $VR { return Some($self.$name.clone()); }
    };
    (@get_string $($rest:tt)*) => {};
    (@set_string $self:ident, $vr:ident, $v:ident, $VR:expr, $name:ident, String) => {
        if $vr == $VR { $self.$name = $v.to_string(); return true; }
    };
    (@set_string $($rest:tt)*) => {};

    (
        $(#[$struct_attr:meta])*
        $vis:vis struct $Struct:ident;
        $(#[$vr_attr:meta])*
        $vr_vis:vis mod $vr_mod:ident;
        $(#[$group_attr:meta])*
        $group_vis:vis enum $Group:ident { $($(#[$variant_attr:meta])* $variant:ident),* $(,)? }
        $(
            $(#[$field_attr:meta])*
            $name:ident ($VR:ident = $vr:literal): $kind:ident = $start:expr, $bounds:tt,
                $unit:expr, $variability:ident, $structural:ident, [$($group:ident),*],
                $description:literal;
        )+
    ) => {
        $(#[$vr_attr])*
        $vr_vis mod $vr_mod {
            $(
                #[doc = concat!("`", stringify!($name), "`: ", $description)]
                pub const $VR: u32 = $vr;
            )+
        }

        $(#[$group_attr])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        $group_vis enum $Group {
            $($(#[$variant_attr])* $variant,)*
        }

        $(#[$struct_attr])*
        #[derive(Debug, Clone, PartialEq, ::serde::Serialize, ::serde::Deserialize)]
        $vis struct $Struct {
            $(
                $(#[$field_attr])*
                #[doc = concat!("`", stringify!($name), "`: ", $description)]
                pub $name: $crate::settings!(@type $kind),
            )+
        }

        impl Default for $Struct {
            /// The start values of the table.
            fn default() -> Self {
                $Struct {
                    $($name: $crate::settings!(@default $kind, $start),)+
                }
            }
        }

        // A table without a setting of some type leaves that type's getter and setter unused.
        #[allow(dead_code, unused_variables)]
        impl $Struct {
            /// The settings' rows of the variable table, in table order.
            pub fn rows() -> ::std::vec::Vec<$crate::fmi::model::Variable> {
                use $crate::fmi::model::{var, Causality, Start, Variability};
                ::std::vec![$({
                    let row = var(
                        stringify!($name),
                        $vr,
                        Causality::Parameter,
                        Variability::$variability,
                        Start::RealCalculated,
                        $unit,
                        $description,
                    );
                    $crate::settings!(@structural
                        $crate::settings!(@bounds
                            $crate::settings!(@row $kind, row, $start), $bounds),
                        $structural)
                }),+]
            }

            /// The settings whose value the initial unknowns of `group` depend on, in table
            /// order.
            pub fn feeding(group: $Group) -> ::std::vec::Vec<&'static str> {
                let mut names = ::std::vec::Vec::new();
                $(
                    let groups: &[$Group] = &[$($Group::$group),*];
                    if groups.contains(&group) {
                        names.push(stringify!($name));
                    }
                )+
                names
            }

            /// Every declared bound of the settings; the error names the first setting out of
            /// its range, its value and the range.
            pub fn check_ranges(&self) -> ::std::result::Result<(), ::std::string::String> {
                $($crate::settings!(@check self, $name, $bounds);)+
                Ok(())
            }

            /// A Real setting by value reference.
            pub fn get_real(&self, vr: u32) -> Option<f64> {
                $($crate::settings!(@get_real self, vr, $vr_mod::$VR, $name, $kind);)+
                None
            }

            /// Sets a Real setting; false when `vr` is none.
            pub fn set_real(&mut self, vr: u32, value: f64) -> bool {
                $($crate::settings!(@set_real self, vr, value, $vr_mod::$VR, $name, $kind);)+
                false
            }

            /// An Integer or Enumeration setting (its code) by value reference.
            pub fn get_integer(&self, vr: u32) -> Option<i32> {
                $($crate::settings!(@get_integer self, vr, $vr_mod::$VR, $name, $kind);)+
                None
            }

            /// Sets an Integer or Enumeration setting (by its code); false when `vr` is none
            /// or the code is no item.
            pub fn set_integer(&mut self, vr: u32, value: i32) -> bool {
                $($crate::settings!(@set_integer self, vr, value, $vr_mod::$VR, $name, $kind);)+
                false
            }

            /// A Boolean setting by value reference.
            pub fn get_boolean(&self, vr: u32) -> Option<bool> {
                $($crate::settings!(@get_boolean self, vr, $vr_mod::$VR, $name, $kind);)+
                None
            }

            /// Sets a Boolean setting; false when `vr` is none.
            pub fn set_boolean(&mut self, vr: u32, value: bool) -> bool {
                $($crate::settings!(@set_boolean self, vr, value, $vr_mod::$VR, $name, $kind);)+
                false
            }

            /// A String setting by value reference.
            pub fn get_string(&self, vr: u32) -> Option<::std::string::String> {
                $($crate::settings!(@get_string self, vr, $vr_mod::$VR, $name, $kind);)+
                None
            }

            /// Sets a String setting; false when `vr` is none.
            pub fn set_string(&mut self, vr: u32, value: &str) -> bool {
                $($crate::settings!(@set_string self, vr, value, $vr_mod::$VR, $name, $kind);)+
                false
            }
        }
    };
}

pub use crate::{fmu_enum, settings};

#[cfg(test)]
mod tests {
    use crate::fmi::model::{Causality, Start, Variability};

    #[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
    enum Mode {
        Slow,
        Fast,
    }

    crate::fmu_enum! {
        Mode, "Mode", "A test enumeration" {
            Mode::Slow = 0, "slow", "slowly";
            Mode::Fast = 1, "fast", "fast";
        }
    }

    const UNIT: Option<&str> = Some("m");

    crate::settings! {
        /// A test table with one setting of each kind.
        struct Dummy;
        /// Its value references.
        mod dvr;
        /// Its groups of initial unknowns.
        enum Fed { A, B }
        gain (GAIN = 7): Real = 2.5, [0, 10], UNIT, Tunable, plain, [A], "A gain";
        count (COUNT = 3): Integer = 4, [1, 8], None, Fixed, structural, [], "A count";
        on (ON = 1): Boolean = true, -, None, Fixed, plain, [B], "A switch";
        file (FILE = 2): String = "a.csv", -, None, Fixed, plain, [], "A file";
        mode (MODE = 4): Mode = Mode::Fast, -, None, Fixed, plain, [A, B], "A mode";
    }

    #[test]
    fn one_line_per_setting_makes_the_struct_rows_get_set_and_checks() {
        let mut d = Dummy::default();
        assert_eq!(
            (d.gain, d.count, d.on, d.file.as_str(), d.mode),
            (2.5, 4, true, "a.csv", Mode::Fast)
        );
        let rows = Dummy::rows();
        let names: Vec<&str> = rows.iter().map(|r| r.name).collect();
        assert_eq!(names, ["gain", "count", "on", "file", "mode"]);
        assert_eq!(rows[0].start, Start::Real(2.5));
        assert_eq!((rows[0].min, rows[0].max), (Some(0.0), Some(10.0)));
        assert_eq!(rows[0].variability, Variability::Tunable);
        assert_eq!(rows[0].unit, Some("m"));
        assert!(rows[1].structural && !rows[0].structural);
        assert!(rows.iter().all(|r| r.causality == Causality::Parameter));
        assert_eq!(rows[4].start, Start::Enumeration(1));
        assert_eq!(rows[4].enumeration.unwrap().name, "Mode");
        assert_eq!(
            rows.iter().map(|r| r.vr).collect::<Vec<_>>(),
            [7, 3, 1, 2, 4]
        );
        assert_eq!(dvr::GAIN, 7);

        assert!(d.set_real(dvr::GAIN, 11.0));
        assert_eq!(d.get_real(dvr::GAIN), Some(11.0));
        assert!(d.check_ranges().unwrap_err().contains("gain = 11"));
        assert!(!d.set_real(dvr::COUNT, 1.0), "COUNT is no Real");
        assert!(d.set_integer(dvr::COUNT, 2));
        assert!(d.set_integer(dvr::MODE, 0));
        assert_eq!(d.mode, Mode::Slow);
        assert!(!d.set_integer(dvr::MODE, 2), "2 is no item");
        assert_eq!(d.get_integer(dvr::MODE), Some(0));
        assert!(d.set_boolean(dvr::ON, false) && d.get_boolean(dvr::ON) == Some(false));
        assert!(d.set_string(dvr::FILE, "b.csv"));
        assert_eq!(d.get_string(dvr::FILE).as_deref(), Some("b.csv"));
        assert_eq!(Dummy::feeding(Fed::A), ["gain", "mode"]);
        assert_eq!(Dummy::feeding(Fed::B), ["on", "mode"]);
    }
}
