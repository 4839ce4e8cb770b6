"""The list of subcommands, registered on the root app in pipeline order.

A command module defines plain functions with ``Annotated`` typer options; it
is listed here once the stage behind it works.
"""

from __future__ import annotations

import typer


def register(app: typer.Typer) -> None:
    """Attach every working subcommand to ``app``."""
    from ballbotnav.cli import bench, campaign, demo, design, emulator, execute, inspection, library, limit, plan, plot
    from ballbotnav.cli import policies
    from ballbotnav.cli import model as model_command

    app.command("design-primitives")(design.design_primitives_command)
    app.command("synthesize-policies")(policies.synthesize_policies_command)
    app.command("verify")(policies.verify_command)
    app.command("instantiate")(library.instantiate_command)
    app.command("graph")(library.graph_command)
    app.command("plan")(plan.plan_command)
    app.command("simulate")(execute.simulate_command)
    app.command("run")(execute.run_command)
    app.command("model")(model_command.model)
    app.command("limit")(limit.limit)
    app.command("campaign")(campaign.campaign)
    app.command("plot")(plot.plot)
    app.command("demo")(demo.demo)
    app.command("robot-emulator")(emulator.robot_emulator)
    app.command("inspect")(inspection.inspect)
    app.command("bench")(bench.bench)
    app.command("check")(inspection.check)
