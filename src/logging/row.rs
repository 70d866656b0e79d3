//! Named CSV rows: a struct whose field names are its columns, in their order
//! of declaration ([`crate::csv_row!`]), so a schema is written once and a
//! value goes into a column by name, never by position.

use super::csv::{Cell, CsvLog};
use anyhow::Result;
use serde::{Deserialize, Serialize};

/// A row of one CSV schema.
pub trait Row {
    /// The columns, in order: the struct's field names.
    const COLUMNS: &'static [&'static str];
    /// The values, one per column, in the same order.
    fn cells(&self) -> Vec<Cell>;
}

/// A value that fills one CSV cell.
pub trait ToCell {
    fn to_cell(&self) -> Cell;
}

macro_rules! to_cell_via_from {
    ($($t:ty),*) => { $(impl ToCell for $t { fn to_cell(&self) -> Cell { Cell::from(self.clone()) } })* };
}
to_cell_via_from!(i64, u64, usize, f64, f32, bool, String);

impl<T: ToCell> ToCell for Option<T> {
    fn to_cell(&self) -> Cell {
        self.as_ref().map_or(Cell::Missing, ToCell::to_cell)
    }
}

/// A running mean between two log rows; an empty one is a missing cell.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Mean {
    pub sum: f64,
    pub count: u64,
}

impl Mean {
    pub fn add(&mut self, v: f64) {
        self.sum += v;
        self.count += 1;
    }

    pub fn value(&self) -> Option<f64> {
        (self.count > 0).then(|| self.sum / self.count as f64)
    }
}

impl ToCell for Mean {
    fn to_cell(&self) -> Cell {
        self.value().to_cell()
    }
}

/// Define a struct whose fields are the columns of a CSV schema:
///
/// ```ignore
/// hammerlab::csv_row! {
///     /// `pretrain.csv`.
///     pub struct PretrainRow { pub frame: u64, pub step: u64, pub bc_loss: f64 }
/// }
/// ```
///
/// implements [`Row`] (`COLUMNS` = `["frame", "step", "bc_loss"]`); every field
/// type must implement [`ToCell`].
#[macro_export]
macro_rules! csv_row {
    ($(#[$meta:meta])* $vis:vis struct $name:ident { $($(#[$fmeta:meta])* $fvis:vis $field:ident : $ty:ty),* $(,)? }) => {
        $(#[$meta])*
        $vis struct $name { $($(#[$fmeta])* $fvis $field: $ty),* }
        impl $crate::logging::Row for $name {
            const COLUMNS: &'static [&'static str] = &[$(stringify!($field)),*];
            fn cells(&self) -> Vec<$crate::logging::Cell> {
                vec![$($crate::logging::ToCell::to_cell(&self.$field)),*]
            }
        }
    };
}

impl CsvLog {
    /// Write a named row; its schema must be this log's.
    pub fn write<R: Row>(&mut self, row: &R) -> Result<()> {
        if R::COLUMNS != self.columns() {
            anyhow::bail!(
                "{}: a row of columns {} for a log of {}",
                self.path().display(),
                R::COLUMNS.join(","),
                self.columns().join(",")
            );
        }
        self.row(&row.cells())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    crate::csv_row! {
        struct Probe { frame: u64, loss: Mean, name: String, note: Option<f64> }
    }

    #[test]
    fn columns_follow_the_fields() {
        let mut loss = Mean::default();
        assert_eq!(loss.to_cell(), Cell::Missing);
        loss.add(1.0);
        loss.add(2.0);
        let p = Probe { frame: 4, loss, name: "a".into(), note: None };
        assert_eq!(Probe::COLUMNS, &["frame", "loss", "name", "note"]);
        assert_eq!(p.cells(), vec![Cell::Int(4), Cell::Float(1.5), Cell::Str("a".into()), Cell::Missing]);
    }
}
