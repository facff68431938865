<?xml version="1.0"?>
<!-- ferry: the wire contract between the ground station (ferry_gcs) and the simulated
     ferry radio / sensor nodes (sitl_sim). Extends common.xml; ids 53400-53409 are ours
     (no collision with any dialect shipped in pymavlink 2.4.50). See docs/PROTOCOL.md. -->
<mavlink>
  <include>common.xml</include>
  <version>3</version>
  <dialect>0</dialect>
  <enums>
    <enum name="FERRY_TOUR_FLAGS" bitmask="true">
      <description>Outcome flags of one data-ferry tour.</description>
      <entry value="1" name="FERRY_TOUR_FLAG_FAILSAFE">
        <description>The flown length exceeded d_max; every node then transmitted at P_max.</description>
      </entry>
      <entry value="2" name="FERRY_TOUR_FLAG_ABORTED">
        <description>The tour was aborted (d_hardmax, RTL, disarm or mission change); do not learn from it.</description>
      </entry>
      <entry value="4" name="FERRY_TOUR_FLAG_COMPLETE">
        <description>The aircraft reached the tour's end point c with every node's data delivered.</description>
      </entry>
    </enum>
  </enums>
  <messages>
    <message id="53400" name="FERRY_TOUR_SUMMARY">
      <description>Ferry radio to GCS: the whole-tour part of a tour report. Sent at the end of a tour and again on FERRY_TOUR_REPORT_REQUEST, followed by one FERRY_TOUR_NODE per node. Keyed by tour_id, so a duplicate is harmless.</description>
      <field type="uint8_t" name="target_system">System ID of the GCS (0 = broadcast).</field>
      <field type="uint8_t" name="target_component">Component ID of the GCS (0 = broadcast).</field>
      <field type="uint32_t" name="tour_id">Tour id set by the GCS (ferry radio param TOUR_ID) before the tour.</field>
      <field type="double" name="length_m" units="m">Flown path length from the tour start a to the end c.</field>
      <field type="double" name="duration_s" units="s">Flight time of the tour.</field>
      <field type="double" name="d_max_m" units="m">Soft range limit the radio applied for the failsafe (inf encoded as -1).</field>
      <field type="uint8_t" name="flags" enum="FERRY_TOUR_FLAGS" display="bitmask">Outcome flags.</field>
      <field type="uint8_t" name="node_count">Number of FERRY_TOUR_NODE messages that belong to this report.</field>
      <extensions/>
      <field type="uint64_t" name="nonce">The attempt's nonce: radio params NONCE_HI * 2^24 + NONCE_LO as set before the tour (0 = none set). The GCS refuses a report whose nonce is not the one it pushed for this attempt.</field>
    </message>
    <message id="53401" name="FERRY_TOUR_NODE">
      <description>Ferry radio to GCS: one sensor node's part of a tour report.</description>
      <field type="uint8_t" name="target_system">System ID of the GCS (0 = broadcast).</field>
      <field type="uint8_t" name="target_component">Component ID of the GCS (0 = broadcast).</field>
      <field type="uint32_t" name="tour_id">Tour id this record belongs to.</field>
      <field type="uint8_t" name="node_index">Index of the node (0-based, in the radio's node order).</field>
      <field type="uint8_t" name="node_count">Number of nodes in the report.</field>
      <field type="uint8_t" name="node_component">MAVLink component id of the node.</field>
      <field type="double" name="energy_j" units="J">Transmit energy sum(P dt) the node spent in this tour.</field>
      <field type="double" name="delivered_bits" units="bit">Data the node delivered to the aircraft.</field>
      <field type="double" name="req_bits" units="bit">Data the node had to deliver.</field>
      <field type="double" name="eligibility_p_target">Sum over the tour's policy draws of d log pi / d P_target (eq. 14, first row).</field>
      <field type="double" name="eligibility_rt">Sum over the tour's policy draws of d log pi / d R_T (eq. 14, second row).</field>
      <extensions/>
      <field type="uint64_t" name="nonce">The attempt's nonce, as in FERRY_TOUR_SUMMARY.</field>
    </message>
    <message id="53402" name="FERRY_TOUR_REPORT_REQUEST">
      <description>GCS to ferry radio: (re)send the report of a tour. Answered with FERRY_TOUR_SUMMARY + FERRY_TOUR_NODE messages, or FERRY_TOUR_SUMMARY with node_count 0 and no flags if the tour is unknown or not finished.</description>
      <field type="uint8_t" name="target_system">System ID.</field>
      <field type="uint8_t" name="target_component">Component ID of the ferry radio.</field>
      <field type="uint32_t" name="tour_id">Tour id wanted.</field>
    </message>
    <message id="53403" name="FERRY_TOUR_REPORT_ACK">
      <description>GCS to ferry radio: the report of tour_id arrived whole; stop re-sending it.</description>
      <field type="uint8_t" name="target_system">System ID.</field>
      <field type="uint8_t" name="target_component">Component ID of the ferry radio.</field>
      <field type="uint32_t" name="tour_id">Tour id acknowledged.</field>
    </message>
    <message id="53404" name="FERRY_NODE_INFO">
      <description>Sensor node to GCS: who sits behind this node component. Sent by every node component in answer to MAV_CMD_REQUEST_MESSAGE (param1 = 53404), addressed to it or broadcast (target component 0). The GCS maps mission nodes to components by node_id, so a mission may list the nodes in any order.</description>
      <field type="uint8_t" name="target_system">System ID of the GCS (0 = broadcast).</field>
      <field type="uint8_t" name="target_component">Component ID of the GCS (0 = broadcast).</field>
      <field type="char[16]" name="node_id">The node's id (the world's and the mission's nodes[].id), NUL-padded ASCII.</field>
      <field type="uint8_t" name="node_index">Index of the node in the radio's node order (0-based): the index SERVEk, REQj and FERRY_TOUR_NODE.node_index use.</field>
      <field type="uint8_t" name="node_count">Number of sensor nodes the ferry radio serves (every node component reports the same).</field>
      <field type="float" name="req_bits" units="bit">The node's own data requirement (the radio's default REQj; informative).</field>
    </message>
  </messages>
</mavlink>
