//! `compare --csv`: every field of a row, then the row's place in its sweep (`index`, `sweep`,
//! `variants`, `shard`), so that a slice's CSV says which sweep and which slice it is and
//! `--merge` can join slices without a CSV parser (the last four fields are never quoted).

use symbench::job::compare::{CompareRow, Sweep};

/// The header line.
pub const HEADER: &str = "variant,model,quantizer,cells,states,inputs,transitions,mean_successors,self_loops,build_secs,synth_secs,threads,winning,winning_share,initial_winning,spec_met,outcome,completion_secs,cells_visited,guarantee_on_plant,check_violations,index,sweep,variants,shard";

/// A CSV field, quoted when it holds a comma, a quote or a newline.
fn field(s: &str) -> String {
    if s.contains([',', '"', '\n']) { format!("\"{}\"", s.replace('"', "\"\"")) } else { s.to_string() }
}

/// One row's line.
pub fn line(r: &CompareRow, sweep: &Sweep) -> String {
    let fields = [
        field(&r.variant),
        r.model.to_string(),
        field(&r.quantizer),
        r.cells.to_string(),
        r.states.to_string(),
        r.inputs.to_string(),
        r.transitions.to_string(),
        r.mean_successors.to_string(),
        r.self_loops.to_string(),
        r.build_secs.to_string(),
        r.synth_secs.to_string(),
        r.threads.to_string(),
        r.winning.to_string(),
        r.winning_share.to_string(),
        r.initial_winning.to_string(),
        r.spec_met.to_string(),
        r.outcome.to_string(),
        r.completion_secs.map_or(String::new(), |t| t.to_string()),
        r.cells_visited.to_string(),
        r.guarantee_on_plant.to_string(),
        r.check_violations.map_or(String::new(), |n| n.to_string()),
        r.index.to_string(),
        sweep.id.clone(),
        sweep.variants.to_string(),
        sweep.shard.to_string(),
    ];
    fields.join(",")
}

/// The place a line gives: (the row's fields before it, index, sweep id, variants, shard).
pub struct Place<'a> {
    /// The line up to its place fields.
    pub fields: &'a str,
    /// `index`.
    pub index: &'a str,
    /// `sweep`.
    pub sweep: &'a str,
    /// `variants`.
    pub variants: &'a str,
    /// `shard`.
    pub shard: &'a str,
}

/// Splits a line's last four fields off; `None` if it has fewer than five.
pub fn place(line: &str) -> Option<Place<'_>> {
    let mut parts = line.rsplitn(5, ',');
    let shard = parts.next()?;
    let variants = parts.next()?;
    let sweep = parts.next()?;
    let index = parts.next()?;
    let fields = parts.next()?;
    Some(Place { fields, index, sweep, variants, shard })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_are_quoted_and_the_place_splits_off() {
        assert_eq!(field("a[x=1,y=2]"), "\"a[x=1,y=2]\"");
        assert_eq!(field("say \"hi\""), "\"say \"\"hi\"\"\"");
        let p = place("\"w[a=1,b=2]\",x,7,0123456789abcdef,12,2/3").expect("five fields");
        assert_eq!(
            (p.fields, p.index, p.sweep, p.variants, p.shard),
            ("\"w[a=1,b=2]\",x", "7", "0123456789abcdef", "12", "2/3")
        );
        assert!(place("a,b,c").is_none());
        assert_eq!(HEADER.split(',').count(), 25);
    }
}
