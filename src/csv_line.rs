//! CSV rows written and read through the `csv` crate, the standard for the format: a field with a
//! comma, a quote or a line break is quoted and its quotes doubled (RFC 4180), every other field is
//! written as it is, and rows end in `\n`. Rows are formatted whole before they are written, so an
//! appending log hands the file only whole rows (a kill leaves at most one row cut short).

/// One CSV row of `fields`, newline included.
pub fn line<S: AsRef<[u8]>>(fields: impl IntoIterator<Item = S>) -> String {
    let mut w = csv::WriterBuilder::new().terminator(csv::Terminator::Any(b'\n')).from_writer(Vec::new());
    // Writing to a Vec cannot fail, and the fields are UTF-8 (they are &str or String).
    w.write_record(fields).expect("a CSV row writes to memory");
    let bytes = w.into_inner().expect("a CSV row flushes to memory");
    String::from_utf8(bytes).expect("CSV of UTF-8 fields is UTF-8")
}

/// The rows of a CSV text (header included), each with the line it starts on (from 1). A row
/// that does not parse ends the list with its error.
pub fn rows(text: &str) -> Vec<(u64, Result<csv::StringRecord, String>)> {
    let mut r = csv::ReaderBuilder::new().has_headers(false).flexible(true).from_reader(text.as_bytes());
    let mut out = Vec::new();
    for record in r.records() {
        match record {
            Ok(rec) => out.push((rec.position().map_or(0, |p| p.line()), Ok(rec))),
            Err(e) => {
                let at = e.position().map_or(0, |p| p.line());
                out.push((at, Err(e.to_string())));
                break;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_with_commas_quotes_or_line_breaks_are_quoted_and_read_back_whole() {
        assert_eq!(line(["a", "1.5", ""]), "a,1.5,\n");
        let detail = "v.3 (collision on \"e1_0\", lane 0)\nsecond line";
        let row = line(["dqgat", detail, "7"]);
        assert_eq!(row, "dqgat,\"v.3 (collision on \"\"e1_0\"\", lane 0)\nsecond line\",7\n");
        let read = rows(&format!("policy,detail,n\n{row}"));
        assert_eq!(read.len(), 2);
        let (at, rec) = &read[1];
        let rec = rec.as_ref().unwrap();
        assert_eq!((*at, &rec[0], &rec[1], &rec[2]), (2, "dqgat", detail, "7"));
    }
}
