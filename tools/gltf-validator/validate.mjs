// Validate .glb files with the Khronos glTF validator; prints one JSON report per file
// (numErrors, numWarnings, messages) and exits 1 when any file has an error or a warning.
import { readFileSync } from "node:fs";
import validator from "gltf-validator";

let bad = 0;
for (const path of process.argv.slice(2)) {
  const report = await validator.validateBytes(new Uint8Array(readFileSync(path)), { uri: path });
  const issues = report.issues;
  const summary = {
    path,
    numErrors: issues.numErrors,
    numWarnings: issues.numWarnings,
    messages: issues.messages.filter((m) => m.severity <= 1).slice(0, 20).map((m) => `${m.code}: ${m.message} (${m.pointer ?? ""})`),
  };
  if (issues.numErrors || issues.numWarnings) bad += 1;
  console.log(JSON.stringify(summary));
}
process.exitCode = bad ? 1 : 0; // not process.exit(): it would cut a piped stdout short
