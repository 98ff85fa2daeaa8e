//! A trace as SUMO's FCD export (`--fcd-output`), for runs SUMO did not simulate, so every
//! stored run can be read by SUMO's own tools.

use super::trace::TraceStep;
use std::fmt::Write as _;

/// Per time step, every vehicle's centre, navigational angle (degrees clockwise from
/// north), speed and lane.
pub fn fcd_export(trace: &[TraceStep]) -> String {
    let mut out = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<fcd-export>\n");
    let angle = |psi: f64| (90.0 - psi.to_degrees()).rem_euclid(360.0);
    for step in trace {
        let _ = writeln!(out, "    <timestep time=\"{:.2}\">", step.t);
        let e = &step.ego;
        let _ = writeln!(
            out,
            "        <vehicle id=\"ego\" x=\"{:.2}\" y=\"{:.2}\" angle=\"{:.2}\" type=\"ego\" speed=\"{:.2}\" pos=\"{:.2}\" lane=\"road_{}\"/>",
            e.state.x,
            e.state.y,
            angle(e.state.psi),
            e.state.vx.hypot(e.state.vy),
            e.state.x,
            e.lane
        );
        for o in &step.others {
            let _ = writeln!(
                out,
                "        <vehicle id=\"{}\" x=\"{:.2}\" y=\"{:.2}\" angle=\"{:.2}\" type=\"car\" speed=\"{:.2}\" pos=\"{:.2}\" lane=\"road_{}\"/>",
                o.id,
                o.x,
                o.y,
                angle(o.psi),
                o.speed,
                o.x,
                o.lane
            );
        }
        out.push_str("    </timestep>\n");
    }
    out.push_str("</fcd-export>\n");
    out
}
