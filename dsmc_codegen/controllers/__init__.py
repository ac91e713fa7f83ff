"""Controller kinds as plug-ins (``base.ControllerKind``), their registry, the options
object that every entry point shares, and the generate step that plans and renders."""
