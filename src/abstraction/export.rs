//! The abstraction as JSON, for checking the relation independently of this tool.

use std::io::Write;

use crate::abstraction::overapprox::Overapproximation;
use crate::abstraction::store::Abstraction;

/// The export's format name.
pub const FORMAT: &str = "symbench-abstraction";

/// Writes the abstraction as JSON (`"format": "symbench-abstraction"`, the version of
/// [`crate::output::EXPORT_FORMATS`]): the cells with bounds, `q` and, for zoom cells,
/// `zoom_parent` (the grid cell they refine); the inputs; and one `[cell, input, [succ, ...]]`
/// row per admissible pair, so that the relation can be verified independently. Sealed with a
/// checksum as its last member ([`crate::output::seal`]).
pub fn export_json(
    out: &mut dyn Write,
    over: &Overapproximation<'_>,
    abstraction: &Abstraction,
) -> std::io::Result<()> {
    crate::output::seal(out, |out| write_document(out, over, abstraction))
}

fn write_document(
    out: &mut dyn Write,
    over: &Overapproximation<'_>,
    abstraction: &Abstraction,
) -> std::io::Result<()> {
    let partition = over.partition();
    let params = over.params();
    writeln!(out, "{{")?;
    writeln!(out, "  \"format\": \"{FORMAT}\",")?;
    writeln!(out, "  \"version\": {},", crate::output::export_version(FORMAT))?;
    writeln!(out, "  \"tau_secs\": {},", json(&params.tau_secs))?;
    writeln!(out, "  \"system\": {},", system_json(over.dynamics()))?;
    writeln!(
        out,
        "  \"growth_bound\": {}, \"overflow\": {}, \"nominal_start\": {}, \"integration\": {}, \"sound\": {},",
        json(&params.growth_bound.name()),
        json(&params.overflow.name()),
        json(&params.nominal_start),
        json(params.integration.name()),
        params.is_sound()
    )?;
    write_cells_and_inputs(out, over)?;
    writeln!(out, "  \"transitions\": [")?;
    let mut first = true;
    for cell in partition.cell_ids() {
        for input in over.inputs().input_ids() {
            let succ = abstraction.post(cell, input);
            if succ.is_empty() {
                continue;
            }
            if !first {
                writeln!(out, ",")?;
            }
            first = false;
            let ids: Vec<u32> = succ.iter().map(|s| s.0).collect();
            write!(out, "    [{}, {}, {}]", cell.0, input.0, json(&ids))?;
        }
    }
    writeln!(out, "\n  ]")?;
    writeln!(out, "}}")?;
    Ok(())
}

/// The system as both exports give it: name, dimensions, parameters, the components' names,
/// and for a system written as expressions its f.
pub(crate) fn system_json(dynamics: &dyn crate::model::Dynamics) -> serde_json::Value {
    let parameters: serde_json::Map<String, serde_json::Value> =
        dynamics.parameters().into_iter().map(|(k, v)| (k, serde_json::json!(v))).collect();
    let mut system = serde_json::json!({
        "name": dynamics.name(),
        "state_dim": dynamics.state_dim(),
        "input_dim": dynamics.input_dim(),
        "parameters": parameters,
        "states": dynamics.state_names(),
        "inputs": dynamics.input_names(),
    });
    if let Some(f) = dynamics.expressions() {
        system["f"] = serde_json::json!(f);
    }
    system
}

/// The `domain`, `cells` (with bounds, `q` and, for zoom cells, `zoom_parent`) and `inputs`
/// entries that both exports share, each line ending in a comma.
pub(crate) fn write_cells_and_inputs(
    out: &mut dyn Write,
    over: &Overapproximation<'_>,
) -> std::io::Result<()> {
    let partition = over.partition();
    writeln!(out, "  \"domain\": {},", json(&partition.domain()))?;
    writeln!(out, "  \"cells\": [")?;
    for id in partition.cell_ids() {
        let cell = partition.cell(id);
        let sep = if id.index() + 1 < partition.n_cells() { "," } else { "" };
        let zoom = match cell.zoom_parent {
            Some(g) => format!(", \"zoom_parent\": {}", g.0),
            None => String::new(),
        };
        writeln!(
            out,
            "    {{\"id\": {}, \"lo\": {}, \"hi\": {}, \"q\": {}{zoom}}}{sep}",
            id.0,
            json(&cell.lo),
            json(&cell.hi),
            json(&cell.q)
        )?;
    }
    writeln!(out, "  ],")?;
    let inputs: Vec<&[f64]> = over.inputs().input_ids().map(|u| over.inputs().input(u)).collect();
    writeln!(out, "  \"inputs\": {},", json(&inputs))
}

/// One value as compact JSON (non-finite numbers become `null`).
fn json<T: serde::Serialize + ?Sized>(value: &T) -> String {
    serde_json::to_string(value).unwrap_or_else(|_| "null".into())
}
