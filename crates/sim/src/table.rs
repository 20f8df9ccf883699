//! Typed column tables: built once, rendered to CSV text and (feature `parquet`) written as
//! Parquet with the same column names and the same cells, so the two files cannot drift apart.
//!
//! CSV rendering: integers and booleans with `to_string`, floats with Rust's shortest text that
//! reads back exactly (or a fixed number of decimals), text quoted where it holds `,`, `"` or a
//! newline, and a missing cell (`None`) as an empty field. In Parquet a missing cell is a null.

/// The cells of one column, one per row.
#[derive(Debug, Clone, PartialEq)]
pub enum Cells {
    /// Signed integers (Parquet/Arrow `Int64`).
    Int(Vec<Option<i64>>),
    /// Unsigned integers (`UInt64`), e.g. seeds, which use all 64 bits.
    UInt(Vec<Option<u64>>),
    /// Floats (`Float64`).
    Float {
        /// The values.
        values: Vec<Option<f64>>,
        /// CSV text with this many decimals; `None`: the shortest text that reads back exactly.
        decimals: Option<usize>,
    },
    /// Booleans (`Boolean`).
    Bool(Vec<Option<bool>>),
    /// Text (`Utf8`).
    Text(Vec<Option<String>>),
}

impl Cells {
    /// Number of rows.
    pub fn len(&self) -> usize {
        match self {
            Cells::Int(v) => v.len(),
            Cells::UInt(v) => v.len(),
            Cells::Float { values, .. } => values.len(),
            Cells::Bool(v) => v.len(),
            Cells::Text(v) => v.len(),
        }
    }

    /// No rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The CSV field of row `i` (quoted where needed; empty for a missing cell).
    pub fn csv_cell(&self, i: usize) -> String {
        fn or_empty<T>(x: Option<T>, f: impl FnOnce(T) -> String) -> String {
            x.map_or_else(String::new, f)
        }
        match self {
            Cells::Int(v) => or_empty(v[i], |x| x.to_string()),
            Cells::UInt(v) => or_empty(v[i], |x| x.to_string()),
            Cells::Float { values, decimals } => or_empty(values[i], |x| match decimals {
                Some(d) => format!("{x:.d$}"),
                None => x.to_string(),
            }),
            Cells::Bool(v) => or_empty(v[i], |x| x.to_string()),
            Cells::Text(v) => or_empty(v[i].as_deref(), csv_field),
        }
    }

    /// Some cell is missing.
    pub fn has_missing(&self) -> bool {
        match self {
            Cells::Int(v) => v.iter().any(Option::is_none),
            Cells::UInt(v) => v.iter().any(Option::is_none),
            Cells::Float { values, .. } => values.iter().any(Option::is_none),
            Cells::Bool(v) => v.iter().any(Option::is_none),
            Cells::Text(v) => v.iter().any(Option::is_none),
        }
    }
}

/// One named column.
#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    /// Header name.
    pub name: String,
    /// May hold missing cells (declared nullable in Parquet whatever this table's data, so
    /// every campaign's file has the same schema).
    pub nullable: bool,
    /// The cells.
    pub cells: Cells,
}

impl Column {
    /// Integers that are never missing.
    pub fn int(name: &str, values: impl IntoIterator<Item = i64>) -> Self {
        Self::new(
            name,
            false,
            Cells::Int(values.into_iter().map(Some).collect()),
        )
    }

    /// Unsigned integers that are never missing.
    pub fn uint(name: &str, values: impl IntoIterator<Item = u64>) -> Self {
        Self::new(
            name,
            false,
            Cells::UInt(values.into_iter().map(Some).collect()),
        )
    }

    /// Floats that may be missing (shortest CSV text).
    pub fn float_opt(name: &str, values: impl IntoIterator<Item = Option<f64>>) -> Self {
        let values = values.into_iter().collect();
        Self::new(
            name,
            true,
            Cells::Float {
                values,
                decimals: None,
            },
        )
    }

    /// Floats that are never missing, with `decimals` fixed CSV decimals (`None`: shortest).
    pub fn float(
        name: &str,
        values: impl IntoIterator<Item = f64>,
        decimals: Option<usize>,
    ) -> Self {
        let values = values.into_iter().map(Some).collect();
        Self::new(name, false, Cells::Float { values, decimals })
    }

    /// Booleans that are never missing.
    pub fn bool(name: &str, values: impl IntoIterator<Item = bool>) -> Self {
        Self::new(
            name,
            false,
            Cells::Bool(values.into_iter().map(Some).collect()),
        )
    }

    /// Booleans, possibly missing.
    pub fn bool_opt(name: &str, values: impl IntoIterator<Item = Option<bool>>) -> Self {
        Self::new(name, true, Cells::Bool(values.into_iter().collect()))
    }

    /// Text that is never missing.
    pub fn text(name: &str, values: impl IntoIterator<Item = String>) -> Self {
        Self::new(
            name,
            false,
            Cells::Text(values.into_iter().map(Some).collect()),
        )
    }

    /// Text that may be missing.
    pub fn text_opt(name: &str, values: impl IntoIterator<Item = Option<String>>) -> Self {
        Self::new(name, true, Cells::Text(values.into_iter().collect()))
    }

    fn new(name: &str, nullable: bool, cells: Cells) -> Self {
        Self {
            name: name.to_string(),
            nullable,
            cells,
        }
    }
}

/// Columns of equal length.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Table {
    /// The columns, in file order.
    pub columns: Vec<Column>,
}

impl Table {
    /// Number of rows (0 without columns).
    pub fn rows(&self) -> usize {
        self.columns.first().map_or(0, |c| c.cells.len())
    }

    /// The column names.
    pub fn names(&self) -> Vec<&str> {
        self.columns.iter().map(|c| c.name.as_str()).collect()
    }

    /// The column called `name`.
    pub fn column(&self, name: &str) -> Option<&Column> {
        self.columns.iter().find(|c| c.name == name)
    }

    /// CSV text: a header line, then one line per row, each ending with `\n`.
    pub fn to_csv(&self) -> String {
        debug_assert!(self.columns.iter().all(|c| c.cells.len() == self.rows()));
        let mut s = String::new();
        let header: Vec<String> = self.columns.iter().map(|c| csv_field(&c.name)).collect();
        s.push_str(&header.join(","));
        s.push('\n');
        for i in 0..self.rows() {
            let row: Vec<String> = self.columns.iter().map(|c| c.cells.csv_cell(i)).collect();
            s.push_str(&row.join(","));
            s.push('\n');
        }
        s
    }

    /// Writes the table as a Parquet file (one row group, Snappy): integers `Int64`/`UInt64`,
    /// floats `Float64`, booleans `Boolean`, text `Utf8`; missing cells are nulls.
    #[cfg(feature = "parquet")]
    pub fn write_parquet(&self, path: &std::path::Path) -> Result<(), String> {
        parquet_io::write(self, path).map_err(|e| e.to_string())
    }
}

/// A CSV field: quoted (with `"` doubled) where it holds `,`, `"` or a newline.
pub fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

#[cfg(feature = "parquet")]
mod parquet_io {
    use std::sync::Arc;

    use arrow_array::{
        ArrayRef, BooleanArray, Float64Array, Int64Array, RecordBatch, StringArray, UInt64Array,
    };
    use arrow_schema::{DataType, Field, Schema};
    use parquet::arrow::ArrowWriter;
    use parquet::basic::Compression;
    use parquet::file::properties::WriterProperties;

    use super::{Cells, Table};

    pub(super) fn write(
        t: &Table,
        path: &std::path::Path,
    ) -> Result<(), Box<dyn std::error::Error>> {
        let mut fields = Vec::new();
        let mut arrays: Vec<ArrayRef> = Vec::new();
        for c in &t.columns {
            let (ty, a): (DataType, ArrayRef) = match &c.cells {
                Cells::Int(v) => (DataType::Int64, Arc::new(Int64Array::from(v.clone()))),
                Cells::UInt(v) => (DataType::UInt64, Arc::new(UInt64Array::from(v.clone()))),
                Cells::Float { values, .. } => (
                    DataType::Float64,
                    Arc::new(Float64Array::from(values.clone())),
                ),
                Cells::Bool(v) => (DataType::Boolean, Arc::new(BooleanArray::from(v.clone()))),
                Cells::Text(v) => (DataType::Utf8, Arc::new(StringArray::from(v.clone()))),
            };
            fields.push(Field::new(&c.name, ty, c.nullable || c.cells.has_missing()));
            arrays.push(a);
        }
        let schema = Arc::new(Schema::new(fields));
        let batch = RecordBatch::try_new(schema.clone(), arrays)?;
        let props = WriterProperties::builder()
            .set_compression(Compression::SNAPPY)
            .build();
        let file = std::fs::File::create(path)?;
        let mut w = ArrowWriter::try_new(file, schema, Some(props))?;
        w.write(&batch)?;
        w.close()?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_rendering_of_each_kind() {
        let t = Table {
            columns: vec![
                Column::int("i", [1, -2]),
                Column::uint("u", [u64::MAX, 0]),
                Column::float_opt("f", [Some(300.0), None]),
                Column::float("w", [0.5, 1.0 / 3.0], Some(6)),
                Column::bool("b", [true, false]),
                Column::text("t", ["a,b".to_string(), "say \"x\"".to_string()]),
                Column::text_opt("o", [None, Some("ok".to_string())]),
            ],
        };
        assert_eq!(t.rows(), 2);
        assert_eq!(
            t.to_csv(),
            "i,u,f,w,b,t,o\n\
             1,18446744073709551615,300,0.500000,true,\"a,b\",\n\
             -2,0,,0.333333,false,\"say \"\"x\"\"\",ok\n"
        );
        assert_eq!(Table::default().to_csv(), "\n");
    }
}
